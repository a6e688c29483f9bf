"""The compiled engine: a whole simulated trial in numba (docs/insilico.md "The compiled trial").

Its rooms: layout (array layouts, codes), cache (compiling, the cache key), draws, fish_walls, fish_robot,
fish_kick (the guppy), robot, trial (the timeline and the behaviour). The formulas are the model's rules
(controller.rules), compiled here from their own files.
"""

"""The compiled engine: a whole simulated trial in numba (docs/insilico.md "The compiled trial").

Its rooms: layout (array layouts from the typed records, codes), cache (compiling, the cache key over
every compiled file), hypot and draws (compiled twins of two rules), fish_walls, fish_robot, fish_kick
(the guppy's step), timeline, behaviour and trial (the loop of TrialRun.step). The formulas, transitions
and metrics are the model's rules (controller.rules), compiled here from their own files.
"""

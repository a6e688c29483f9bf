"""The robot's behaviour (docs/method.md §2, 4, 5, 6): milling, approach and lead as an explicit state machine, and the
carefulness policies of the four modes. Pure and deterministic given the numpy Generator passed in.

    from controller.behaviour import Behaviour, Decision, MODES
    b = Behaviour(cfg, "competent", rng, tank)
    d = b.mill(robot, t_s); b.start_trial(t_s); d = b.step(fish, robot, t_s); d = b.stop(t_s)

See docs/behaviour.md.
"""

from controller.behaviour.carefulness import MODES
from controller.behaviour.machine import Behaviour, Decision

__all__ = ["Behaviour", "Decision", "MODES"]

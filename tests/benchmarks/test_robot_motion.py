"""benchmarks/robot_motion.py: approach phases joined through short leads, the per-approach figures of a
scripted trial, and the robot alone on the lead's bursts (the figures docs/guppy-model-fits.md quotes)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.robot_motion import approach_rows, count_rows, joined, lead_alone
from controller.config import load_config
from controller.trial_log import Phase

CFG = load_config(None)
A, L = int(Phase.APPROACH), int(Phase.LEAD)


def test_approach_phases_joined_through_short_leads_by_hand():
    phases = [(0, 10), (12, 20), (30, 35)]  # leads of 2 and 10 steps between them
    assert joined(phases, 0) == [(0, 10, 10), (12, 20, 8), (30, 35, 5)]
    assert joined(phases, 3) == [(0, 20, 18), (30, 35, 5)]  # the lead's steps are not approach
    assert joined(phases, 10) == [(0, 20, 18), (30, 35, 5)]  # a gap of exactly 10 steps is not shorter
    assert joined(phases, 11) == [(0, 35, 23)]
    assert joined([], 5) == []


def test_count_rows_of_a_scripted_trial():
    # dt 0.5 s: approach 4 s, lead 1.5 s, approach 2 s, lead 6 s, approach 1 s (to the end)
    phase = np.array([A] * 8 + [L] * 3 + [A] * 4 + [L] * 12 + [A] * 2)
    c = count_rows(phase, 0.5)
    assert c["leads"] == [1.5, 6.0]
    assert c[0.0] == (3, pytest.approx(7.0 / 3))
    assert c[2.0] == (2, pytest.approx(3.5))  # the first two joined: 6 s of approach, then 1 s
    assert c[5.0] == (2, pytest.approx(3.5))


def test_approach_rows_of_a_scripted_approach():
    # dt 0.5 s: a 3 s approach at carefulness 0.5 (cap 17.5 cm/s), the robot driving at 10 cm/s towards a
    # still fish 30 cm away for 2 s and then standing, then a lead; a last approach cut by the trial's end
    dt = 0.5
    phase = np.array([A] * 6 + [L] * 2 + [A] * 2)
    n = len(phase)
    fish = np.tile([30.0, 0.0], (n, 1))
    x = np.minimum(np.arange(n) * 5.0, 20.0)
    robot = np.stack([x, np.zeros(n)], axis=1)
    careful = np.full(n, 0.5)
    (row,) = approach_rows(phase, careful, fish, robot, dt, CFG)
    assert row["dur"] == pytest.approx(3.0)
    assert row["a"] == pytest.approx(0.5)
    assert row["d0"] == pytest.approx(30.0) and row["d1"] == pytest.approx(10.0)
    assert row["robot"] == pytest.approx(8.0)  # steps 1-5: 10, 10, 10, 10, 0 (step 0 has no speed)
    assert row["stand"] == pytest.approx(1 / 6)  # NaN counts as not standing: 1 of 6 steps
    assert row["of_cap"] == pytest.approx(8.0 / 17.5)
    assert row["fish"] == pytest.approx(0.0) and row["fish_still"] == pytest.approx(5 / 6)


def test_the_robot_alone_in_a_lead_creeps_to_each_burst_target():
    # docs/guppy-model-fits.md ("The robot side and the measurement"): with the default 1 cm for a burst to
    # be done, a 15 cm burst takes 3.2 s and the robot is below 1 cm/s in 37 % of the steps; with 3 cm it
    # hardly stops (1.1 s per burst, a median 11.5 cm/s, as the real robot's 10.0 cm/s while its fish follows)
    slow = lead_alone(CFG)
    assert slow["bursts"] == 19 and slow["s_per_burst"] == pytest.approx(3.16, abs=0.01)
    assert slow["below_1"] == pytest.approx(0.37, abs=0.01)
    assert slow["p50"] == pytest.approx(2.1, abs=0.1)
    fast = lead_alone(load_config(None, {"lead": {"burst_done_cm": 3.0}}))
    assert fast["bursts"] == 55 and fast["p50"] == pytest.approx(11.5, abs=0.1)
    assert fast["below_1"] == pytest.approx(0.12, abs=0.01)
    assert fast["max"] < CFG.lead.speed_factor * CFG.approach.v_max_cm_s / CFG.approach.speed_normaliser

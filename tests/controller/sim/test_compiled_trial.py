"""The compiled trial (controller/sim/compiled_trial.py, numba) against TrialRun stepped in Python: the same
seed gives the same trial, so the summaries and the figure arrays are equal, key for key, in every mode
and through every branch of the timeline (the lid and the box removed, a fish that never leaves the box)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.config import load_config
from controller.insilico import TrialSpec, run_trial
from controller.sim import compiled_trial

pytestmark = pytest.mark.skipif(not compiled_trial.available(), reason="numba is not installed")


def _both(cfg, mode, seed):
    spec = TrialSpec(0, mode, seed, None)
    return (run_trial(cfg, spec, series=True, engine="compiled"),
            run_trial(cfg, spec, series=True, engine="python"))


@pytest.mark.parametrize("mode, seeds", [("competent", (1, 2, 3)), ("fixed", (4, 5)), ("random", (6, 7, 8)),
                                         ("inverse", (9, 10))])
def test_compiled_equals_python(mode, seeds):
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 120.0, "acclimatisation_s": 10.0}})
    for seed in seeds:
        fast, slow = _both(cfg, mode, seed)
        assert fast == slow, (mode, seed, [k for k in slow["summary"] if slow["summary"][k] != fast["summary"].get(k)])
        assert fast["summary"]["status"] == "completed" and fast["summary"]["approach_count"] >= 1


def test_lid_and_box_removed_and_the_printed_form():
    # prompts early: the lid and then the box come off while the fish is still inside (docs/method.md §2)
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 60.0, "acclimatisation_s": 2.0,
                                              "lid_prompt_after_s": 1.0, "box_prompt_after_s": 1.0},
                                 "carefulness": {"form": "printed"}})
    for mode, seed in (("competent", 21), ("random", 22), ("inverse", 23)):
        fast, slow = _both(cfg, mode, seed)
        assert fast == slow


def test_fish_that_never_leaves_is_stopped_the_same():
    cfg = load_config(overrides={"protocol": {"acclimatisation_s": 2.0, "max_emergence_s": 0.5}})
    fast, slow = _both(cfg, "fixed", 31)
    assert fast == slow
    assert fast["summary"]["status"] == "stopped" and fast["summary"]["left_start_box_s"] is None


def test_kernel_hypot_is_pythons():
    import math

    from controller.sim.engine.hypot import cpython_hypot as _hypot

    rng = np.random.default_rng(5)
    for a, b in zip(rng.normal(0, 30, 2000), rng.normal(0, 30, 2000)):
        assert _hypot(a, b) == math.hypot(a, b)
    assert _hypot(3.0, 4.0) == 5.0 and _hypot(0.0, 0.0) == 0.0


def test_the_response_to_the_replica_away_from_its_defaults():
    # the parameters a fit moves most (frightened fish swimming less, bouts steeper in interest, escapes that
    # habituate, freezing, unease) take their own branches in the kernel: the same trials with them far from
    # the defaults
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 120.0, "acclimatisation_s": 10.0},
                                 "guppy": {"wariness_slowing": 0.6, "follow_interest_power": 2.5,
                                           "wariness_sensitisation": -0.5, "zone_intrusion_speed_cm_s": 6.0,
                                           "follow_join_gain": 8.0, "idle_pause_factor": 3.0,
                                           "idle_pause_length_factor": 2.0, "zone_escape_speed_cm_s": 12.0,
                                           "follow_pause_after_escape_s": 20.0, "freeze_chance_per_kick": 0.2,
                                           "unease_gain_per_s": 20.0, "unease_range_cm": 25.0,
                                           "unease_decay_s": 30.0, "unease_power": 3.0, "unease_initial": 0.7}})
    for mode, seed in (("competent", 41), ("fixed", 42), ("random", 43)):
        fast, slow = _both(cfg, mode, seed)
        assert fast == slow, (mode, seed)


def test_a_paced_follower_and_a_lead_away_from_the_fish_alike():
    # [guppy] follow_coast_pace (guppy_formulas.catch_up_kick_factor), follow_escape_factor (escape_hazard_per_s
    # in a bout) and [lead] first_corner_away (behaviour.lead.first_lead_corner) take their own branches in both
    # engines: the same trials with them on
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 120.0, "acclimatisation_s": 10.0},
                                 "guppy": {"follow_coast_pace": 1.0, "follow_escape_factor": 0.3},
                                 "lead": {"first_corner_away": True}})
    for mode, seed in (("competent", 51), ("fixed", 52), ("random", 53)):
        fast, slow = _both(cfg, mode, seed)
        assert fast == slow, (mode, seed)


def test_the_random_robot_correcting_by_the_approach_alike():
    # [carefulness] random_correction "approach" (behaviour.carefulness.close_random_span: chi corrected at the
    # approach's end by its length; the default "held" runs in the other tests) takes its own branch in both
    # engines: the same random trials
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 120.0, "acclimatisation_s": 10.0},
                                 "carefulness": {"random_correction": "approach"}})
    for seed in (61, 62, 63):
        fast, slow = _both(cfg, "random", seed)
        assert fast == slow, seed


def test_the_engine_takes_the_objects_typed_records():
    # compiled_inputs builds TrialParams from Behaviour.params, carefulness_params, ScoreState.params,
    # TrialRun.timeline_params, Tank.start_box_params and SimulatedWorld.contact_params (no private
    # attributes, no field filled by hand): each carries the configured values
    from controller.behaviour.carefulness import carefulness_params
    from controller.loop import simulated_trial
    from controller.modes import Mode
    from controller.sim.engine.layout import TrialParams

    cfg = load_config(overrides={"protocol": {"acclimatisation_s": 7.0, "lid_prompt_after_s": 33.0,
                                              "trial_duration_s": 123.0},
                                 "robot": {"target_margin_cm": 4.0}, "guppy": {"contact_push_speed_cm_s": 9.0},
                                 "metrics": {"interaction_zone_cm": 41.0, "follow_decay": 2.5},
                                 "carefulness": {"eta": 0.07, "form": "printed"},
                                 "tank": {"start_box_corner": "top_right"}})
    run = simulated_trial(cfg, Mode.INVERSE, 5, None, in_memory=True)
    try:
        beh, timeline, contacts = run.behaviour.params(), run.timeline_params(), run.world.contact_params()
        care, scores, box = (carefulness_params(cfg.carefulness, Mode.INVERSE), run.behaviour.scores.params(),
                             run.tank.start_box_params())
        assert beh.lx == run.tank.half_width_cm - 4.0 and beh.ly == run.tank.half_height_cm - 4.0
        assert timeline.acclimatisation_s == 7.0 and timeline.lid_after_s == 33.0
        assert timeline.reaction_s == run.experimenter.reaction_s > 0.0 and timeline.trial_duration_s == 123.0
        assert contacts.max_push_cm == pytest.approx(9.0 * cfg.dt_s)
        assert (care.care_eta, care.care_printed, care.care_sign) == (0.07, 1.0, -1.0)
        assert scores.sc_zone == 41.0 and scores.sc_decay_o == 2.5
        assert (box.tank_sx, box.tank_sy) == (-1.0, -1.0) and box.tank_bcx == run.tank.half_width_cm
        bp = TrialParams(*compiled_trial.compiled_inputs(run)[7])
        records = (beh, care, scores, timeline, box, contacts)
        assert sum(len(r) for r in records) == len(TrialParams._fields)
        for record in records:
            for name, value in record._asdict().items():
                assert getattr(bp, name) == value, name
    finally:
        run.world.close()

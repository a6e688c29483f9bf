"""Property: for any configuration and seed drawn here, the compiled engine's trial is the Python engine's
(the summaries and the figure arrays equal key for key), and without numba ``auto`` falls back to Python."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.config import load_config
from controller.insilico import TrialSpec, run_trial
from controller.modes import MODES
from controller.sim import compiled_trial

_GUPPY = {  # parameter: (low, high), within the configuration's bounds
    "wariness_slowing": (0.0, 0.8),
    "follow_interest_power": (1.0, 4.0),
    "wariness_sensitisation": (-0.5, 9.0),
    "follow_join_gain": (0.0, 8.0),
    "idle_pause_factor": (0.5, 3.0),
    "zone_escape_speed_cm_s": (0.0, 15.0),
    "freeze_chance_per_kick": (0.0, 0.3),
    "unease_gain_per_s": (0.0, 60.0),
    "unease_power": (0.0, 9.0),
    "unease_initial": (0.0, 0.8),
    "welcome_speed_cm_s": (0.0, 15.0),
    "welcome_gain": (0.0, 5.0),
    "welcome_kick_speed_cm_s": (0.0, 25.0),
    "welcome_unease_power": (0.0, 6.0),
    "welcome_crossing_power": (0.0, 4.0),
    "follow_coast_pace": (0.0, 1.0),
    "follow_escape_factor": (0.0, 1.0),
}


@st.composite
def configurations(draw):
    guppy = {k: draw(st.floats(lo, hi, allow_nan=False)) for k, (lo, hi) in _GUPPY.items()
             if draw(st.booleans())}
    protocol = {"trial_duration_s": draw(st.sampled_from([20.0, 45.0])),
                "acclimatisation_s": draw(st.sampled_from([0.0, 2.0, 5.0])),
                "lid_prompt_after_s": draw(st.sampled_from([1.0, 30.0, 180.0])),
                "box_prompt_after_s": draw(st.sampled_from([1.0, 60.0]))}
    carefulness = {"form": draw(st.sampled_from(["integrator", "printed"])),
                   "eta": draw(st.floats(0.01, 0.5)),
                   "random_correction": draw(st.sampled_from(["approach", "held"]))}
    robot = {"speed_cap_cm_s": draw(st.floats(10.0, 40.0))}
    lead = {"first_corner_away": draw(st.booleans())}
    return {"guppy": guppy, "protocol": protocol, "carefulness": carefulness, "robot": robot, "lead": lead}


@pytest.mark.skipif(not compiled_trial.available(), reason="numba is not installed")
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(overrides=configurations(), mode=st.sampled_from(MODES), seed=st.integers(0, 2**31 - 1))
def test_both_engines_give_the_same_trial(overrides, mode, seed):
    cfg = load_config(overrides=overrides)
    spec = TrialSpec(0, mode, seed, None)
    fast = run_trial(cfg, spec, series=True, engine="compiled")
    slow = run_trial(cfg, spec, series=True, engine="python")
    assert fast == slow


def test_auto_falls_back_to_python_without_numba(monkeypatch):
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 10.0, "acclimatisation_s": 1.0}})
    spec = TrialSpec(0, "competent", 3, None)
    python = run_trial(cfg, spec, engine="python")
    monkeypatch.setattr(compiled_trial, "available", lambda: False)

    def no_kernel():
        raise AssertionError("the compiled engine ran without numba")

    monkeypatch.setattr(compiled_trial, "kernel", no_kernel)
    assert run_trial(cfg, spec, engine="auto") == python
    with pytest.raises(ValueError, match="needs numba"):
        run_trial(cfg, spec, engine="compiled")


def test_the_model_runs_where_numba_cannot_be_imported():
    """The rules are plain Python (controller.rules imports no numba): with numba unimportable, ``auto``
    runs the Python engine and gives the same summary."""
    import json
    import subprocess
    import sys

    code = (
        "import sys, json; sys.modules['numba'] = None\n"
        "from controller.config import load_config\n"
        "from controller.insilico import TrialSpec, run_trial\n"
        "from controller.sim import compiled_trial\n"
        "assert not compiled_trial.available()\n"
        "cfg = load_config(overrides={'protocol': {'trial_duration_s': 10.0, 'acclimatisation_s': 1.0}})\n"
        "print(json.dumps(run_trial(cfg, TrialSpec(0, 'competent', 3, None), engine='auto')))\n"
        "assert 'numba' not in [m.split('.')[0] for m in sys.modules if sys.modules[m] is not None]\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 10.0, "acclimatisation_s": 1.0}})
    assert json.loads(out.stdout.strip().splitlines()[-1]) == run_trial(cfg, TrialSpec(0, "competent", 3, None),
                                                                        engine="python")

"""One whole simulated trial compiled with numba: the fast path of in-silico studies (docs/insilico.md).

The same trial as ``simulated_trial(cfg, mode, seed, None)`` stepped by ``TrialRun`` -- one fish, the robot,
the start box and the simulated experimenter (docs/method.md §2 timeline), the behaviour of the mode
(docs/method.md §3-§7), the simulated guppy (docs/method.md §11): the world, the fish and the behaviour are
built by the Python classes (traits, start poses, the first draws); their parameters and state cross as
typed records (GuppyParams, GuppyState, RobotParams, TrialParams) into the compiled engine
(controller.sim.engine), which runs the timeline to its end with the model's own rules (controller.rules:
one source for both engines), drawing its random numbers from the same numpy Generators in the same
blocks. The per-step record (poses, stage, phase, scores, carefulness) comes back as arrays and is
summarised by the same ``summarise`` as a track file; ``tests/controller/sim/test_compiled_trial.py`` and
``tests/controller/sim/test_engines_agree.py`` check that the summaries are equal.

What it does not cover (use the per-trial path): several fish, a camera, a real tank, track files.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from controller.modes import Mode
from controller.statuses import TrialStatus

MODE_CODES = {Mode.COMPETENT: 0, Mode.FIXED: 1, Mode.RANDOM: 2, Mode.INVERSE: 3}

_KERNEL = None
_LOADED = False  # this process has run the kernel once (compiled or loaded from the cache)


def kernel():
    """The compiled trial (numba, compiled at the first call and cached on disk)."""
    global _KERNEL
    if _KERNEL is None:
        from controller.sim.engine import trial

        _KERNEL = trial
    return _KERNEL.run_trial


def available() -> bool:
    """Whether numba can be imported (the fast path needs it)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _pid(pid) -> np.ndarray:
    return np.array(pid.state, dtype=np.float64)


def _draw_buffers(draws) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fish's draw blocks and their positions (controller.sim.draws.Draws) as arrays."""
    return (np.array(draws.normals, dtype=np.float64), np.array(draws.uniforms, dtype=np.float64),
            np.array(draws.idx, dtype=np.int64))


def compiled_inputs(run) -> tuple:
    """The kernel's arguments from a freshly built TrialRun of ``simulated_trial`` (one fish, a robot, the
    start box, the simulated experimenter, not yet stepped): parameters and state from its objects' typed
    records (the fish's GuppyParams / GuppyState, the robot's RobotParams, and TrialParams from
    Behaviour.params, carefulness_params, ScoreState.params, TrialRun.timeline_params,
    Tank.start_box_params and SimulatedWorld.contact_params)."""
    from controller.behaviour.carefulness import (AdaptiveCarefulness, FixedCarefulness, RandomCarefulness,
                                                  carefulness_params)
    from controller.experimenter import SimulatedExperimenter
    from controller.robot.simulated import RobotParams
    from controller.sim.engine.layout import TRIAL_RECORDS

    world = run.world
    if run.step_index != 0 or world.n_fish != 1 or world.robot is None or not run.plan.use_start_box:
        raise ValueError("the compiled trial runs one fish with the robot and the start box, from the start")
    if not isinstance(run.experimenter, SimulatedExperimenter):
        raise ValueError("the compiled trial needs the simulated experimenter")
    fish = world.fish[0]
    robot = world.robot
    beh = run.behaviour
    cfg = run.cfg
    gp = np.array(fish.params(), dtype=np.float64)
    gs = np.array(fish.state(), dtype=np.float64)
    rp = RobotParams(*(float(v) for v in robot.params))
    rs = np.array(robot.state, dtype=np.float64)
    pol = beh.policy
    c = cfg.carefulness
    p = cfg.protocol
    records = (beh.params(), carefulness_params(c, beh.mode), beh.scores.params(), run.timeline_params(),
               run.tank.start_box_params(), world.contact_params())  # in the order of TRIAL_RECORDS
    if tuple(type(r) for r in records) != TRIAL_RECORDS:
        raise AssertionError("compiled_inputs and TRIAL_RECORDS (controller/sim/engine/layout.py) differ")
    bp = np.array([float(v) for r in records for v in r], dtype=np.float64)
    expected = {Mode.COMPETENT: AdaptiveCarefulness, Mode.INVERSE: AdaptiveCarefulness, Mode.FIXED: FixedCarefulness,
                Mode.RANDOM: RandomCarefulness}[beh.mode]
    if not isinstance(pol, expected):
        raise ValueError(f"unexpected carefulness policy {type(pol).__name__} for {beh.mode}")
    reference = np.asarray(c.reference_distribution, dtype=np.float64)
    brng = pol.rng if isinstance(pol, RandomCarefulness) else np.random.default_rng(0)
    corners = tuple((float(x), float(y)) for x, y in beh.lead.corners)
    normals, uniforms, idx = _draw_buffers(fish.draws)
    dt = cfg.dt_s
    n_max = int(math.ceil((p.acclimatisation_s + p.experimenter_reaction_s + p.max_emergence_s
                           + p.trial_duration_s) / dt)) + 10
    return (MODE_CODES[beh.mode], gp, gs, rp, rs, _pid(robot.heading_pid), _pid(robot.speed_pid), bp, corners,
            reference, fish.draws.rng, normals, uniforms, idx, brng, n_max, *world.robot_previous_cm)


def run_compiled(run) -> dict:
    """Run a freshly built TrialRun (see compiled_inputs) to its end in the compiled kernel; returns
    {"steps", "end": "completed"|"stopped", "fish": (T, 3), "robot": (T, 3), "stage", "phase" (int8),
    "carefulness", "avoidance_score", "follow_score"}."""
    from controller.sim.engine.layout import END_COMPLETED, END_STOPPED

    args = compiled_inputs(run)
    n_max = args[15]
    fish = np.empty((n_max, 3))
    robot = np.empty((n_max, 3))
    codes = np.empty((n_max, 2), dtype=np.int8)
    values = np.empty((n_max, 3))
    global _LOADED
    from controller.sim.engine.cache import compile_lock

    # this process's first trial compiles the engine or loads it from the cache: one process at a time
    with contextlib.nullcontext() if _LOADED else compile_lock():
        steps, end, _ = kernel()(*args, fish, robot, codes, values)
    _LOADED = True
    return {"steps": int(steps), "end": {END_COMPLETED: TrialStatus.COMPLETED, END_STOPPED: TrialStatus.STOPPED}.get(end, TrialStatus.RUNNING),
            "fish": fish[:steps], "robot": robot[:steps], "stage": codes[:steps, 0].copy(),
            "phase": codes[:steps, 1].copy(), "carefulness": values[:steps, 0].copy(),
            "avoidance_score": values[:steps, 1].copy(), "follow_score": values[:steps, 2].copy()}


def warm() -> float:
    """Compile the engine now, or load it from numba's cache when it is current (its key covers every file
    it compiles, controller/sim/engine/cache.py): one short trial. The seconds it took. scripts/test runs it
    before the suite, so that parallel test workers and the processes they start load one compiled engine
    instead of each compiling it at once."""
    import time

    from controller.config import load_config

    t0 = time.perf_counter()
    run_seeded(load_config(None, {"protocol": {"trial_duration_s": 2.0}}), Mode.COMPETENT, 0)
    return time.perf_counter() - t0


def run_seeded(cfg, mode: str, seed: int) -> tuple:
    """The trial of ``simulated_trial(cfg, mode, seed, None, in_memory=True)`` run in the kernel: the
    built TrialRun (its world closed) and the record of run_compiled."""
    from controller.loop import simulated_trial

    run = simulated_trial(cfg, mode, seed, None, in_memory=True)
    try:
        rec = run_compiled(run)
    finally:
        run.world.close()
    return run, rec


def _poses(xyh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and (cos, sin) orientations as a track file stores them (float32), read back as float64."""
    pos = xyh[:, :2].astype(np.float32).astype(np.float64)
    ori = np.stack([np.cos(xyh[:, 2]), np.sin(xyh[:, 2])], axis=1).astype(np.float32).astype(np.float64)
    return pos, ori


def compiled_track(run, rec: dict):
    """The Track (controller.tracks) of a compiled run: what reading its track file would give for what the
    summary uses (poses, stage, phase, scores, carefulness, the end event, the parameters)."""
    import json

    from controller.trial_log import PHASE_NAMES, STAGE_NAMES, Event
    from controller.tracks import Entity, Track

    dt = run.dt_s
    fpos, fori = _poses(rec["fish"])
    rpos, rori = _poses(rec["robot"])
    n = rec["steps"]
    t_end = round((n - 1) * dt, 9)
    events = [Event(t_end, "stage", f"ended ({rec['end']}): compiled trial", stage="ended", end_reason=rec["end"])] if rec["end"] != TrialStatus.RUNNING else []
    params = {"mode": run.plan.mode, "seed": run.plan.seed, "use_start_box": True, "world": "simulated",
              "camera": False, "engine": "compiled"}
    return Track(
        path=run.track_path, frequency_hz=float(np.float32(1.0 / dt)),
        entities={"fish_1": Entity("fish_1", "fish", fpos, fori), "robot_1": Entity("robot_1", "robot", rpos, rori)},
        tankside={"stage": rec["stage"], "phase": rec["phase"], "carefulness": rec["carefulness"],
                  "avoidance_score": rec["avoidance_score"], "follow_score": rec["follow_score"]},
        value_names={"phase": list(PHASE_NAMES), "stage": list(STAGE_NAMES)},
        events=events, params=json.loads(json.dumps(params)),
    )


def can_compile(spec_track_path, mode: str | None) -> bool:
    """The compiled path applies: no track file wanted, a robot mode, numba importable."""
    return spec_track_path is None and mode in MODE_CODES and available()

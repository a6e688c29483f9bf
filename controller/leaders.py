"""Leaders: what drives the robot in the trial stage, behind one small interface (docs/leaders.md).

    class Leader(Protocol):
        name: str                                   # the mode's name in experiments, results and files
        def reset(self, seed: int) -> None: ...     # before each trial
        def step(self, obs: LeaderObservation) -> Command: ...   # once per control step (25 Hz)

The paper's four modes (controller.modes.MODES) are leaders (:class:`PaperLeader`, a wrapper of
controller.behaviour.machine.Behaviour); a plug-in leader is found through the entry-point group
``tankside.leaders`` (``name = "package.module:Class"``) or named by its import path
(``--leader package.module:Class``, kept in the environment variable ``TANKSIDE_LEADERS`` so that the
service's trial workers and Dask's workers find it too).

The control loop (controller.loop.TrialRun) calls a leader only in the trial stage; milling in the
acclimatisation and emergence stages belongs to the protocol (docs/method.md §2) and is the same for
every leader. Every plug-in's command passes :func:`check_command` (inside the tank, docs/method.md §1;
clamped ``robot.target_margin_cm`` inside the walls like the paper's targets; speed capped at the paper's
highest cap) and :class:`StepGuard` (an exception or a step over ``STEP_BUDGET_S`` ends the trial). The
paper's modes keep those bounds by construction: the loop calls their behaviour directly (PaperLeader is
their path through the checks, taken with TrialRun's ``guard_paper_mode``).
"""

from __future__ import annotations

import functools
import gc
import importlib
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, runtime_checkable

from controller.modes import MODES, Mode
from controller.world import Pose as _Pose

ENTRY_POINT_GROUP = "tankside.leaders"
ENV_VAR = "TANKSIDE_LEADERS"  # import paths of leaders not installed, separated by commas
STEP_BUDGET_S = 0.010  # a leader's step may take this long (docs/leaders.md "Safety")
WAIT_WINDOW_S = 0.25  # ... and wait beyond it in every step for this long (see StepGuard)


class LeaderError(ValueError):
    """A leader that cannot be found, loaded or told apart from another one (one line, names it)."""


@dataclass(frozen=True, slots=True)
class LeaderObservation:
    """What a leader sees in one control step, in tank coordinates (docs/method.md §1: cm, origin at the
    tank's centre, y up; headings in rad from +x, counter-clockwise). ``fish_*`` None while the fish is
    unseen, ``robot_*`` None while the replica is. ``t_s``: the track file's time; ``trial_time_s``:
    since the trial clock started."""

    t_s: float
    dt_s: float
    stage: str
    fish_xy_cm: tuple[float, float] | None
    fish_heading_rad: float | None
    robot_xy_cm: tuple[float, float] | None
    robot_heading_rad: float | None
    trial_time_s: float = 0.0
    tank_half_width_cm: float = 50.0
    tank_half_height_cm: float = 50.0


def make_observation(t_s: float, dt_s: float, stage: str, fish: Any, robot: Any, trial_time_s: float,
                     half_width_cm: float, half_height_cm: float) -> LeaderObservation:
    """The leader's LeaderObservation from the world's poses (controller.world.Pose or None; NaN coordinates: unseen).
    The control loop and the Gymnasium environment (controller/gym_env.py) make it the same way."""
    fxy = fh = rxy = rh = None
    if fish is not None:
        fx, fy = fish.x_cm, fish.y_cm
        if fx == fx and fy == fy:  # not NaN
            fxy, fh = (fx, fy), fish.heading_rad
    if robot is not None:
        rx, ry = robot.x_cm, robot.y_cm
        if rx == rx and ry == ry:
            rxy, rh = (rx, ry), robot.heading_rad
    return LeaderObservation(t_s, dt_s, stage, fxy, fh, rxy, rh, trial_time_s, half_width_cm, half_height_cm)


@dataclass(slots=True)
class Command:
    """A leader's answer: where the robot drives next (None: hold still) and a short label of what it does,
    recorded per step (``phase``). The labels ``approach`` and ``lead`` are the paper's phases and count as
    such in the analysis (follow episodes are counted in ``lead``, docs/method.md §7); any other label is
    recorded as ``other`` per step and by name in the phase events.

    Optional: ``speed_cap_cm_s`` (default the paper's lead cap; never above the paper's highest cap) and,
    for a leader that keeps them itself, the step's ``carefulness``, ``avoidance_score``, ``follow_score``
    and ``events`` (otherwise the loop computes the scores, docs/method.md §3, and records carefulness NaN)."""

    target_xy_cm: tuple[float, float] | None
    phase: str = "lead"
    speed_cap_cm_s: float | None = None
    carefulness: float | None = None
    avoidance_score: float | None = None
    follow_score: float | None = None
    events: tuple = ()


@runtime_checkable
class Leader(Protocol):
    name: str

    def reset(self, seed: int) -> None: ...

    def step(self, obs: LeaderObservation) -> Command: ...


# -- the paper's modes as leaders ------------------------------------------------------------------------
class PaperLeader:
    """One of the paper's modes (docs/method.md §4-§6): the behaviour machine behind the Leader interface.
    ``behaviour`` is also the protocol's milling for this trial (the same object, so the numbers are those
    of the compiled engine)."""

    version = None  # the software's own version

    def __init__(self, mode: str, behaviour: Any) -> None:
        self.name = mode
        self.behaviour = behaviour

    def reset(self, seed: int) -> None:  # the trial's behaviour is made per trial with its own generator
        pass

    def start_trial(self, t_s: float) -> None:
        self.behaviour.start_trial(t_s)

    def step(self, obs: LeaderObservation) -> Command:
        fxy = obs.fish_xy_cm
        rxy = obs.robot_xy_cm
        fish = None if fxy is None else _Pose(fxy[0], fxy[1], obs.fish_heading_rad)
        robot = None if rxy is None else _Pose(rxy[0], rxy[1], obs.robot_heading_rad)
        d = self.behaviour.step(fish, robot, obs.t_s)
        return Command(d.target_cm, _PHASE_LABELS[d.phase], d.speed_cap_cm_s, d.carefulness, d.avoidance_score,
                       d.follow_score, d.events)


def _phase_labels() -> dict:
    from controller.trial_log import Phase

    return {p: p.name.lower() for p in Phase}


_PHASE_LABELS = _phase_labels()


# -- finding leaders -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LeaderSpec:
    """A leader as the registry knows it: its name, where it comes from (``paper``, ``entry point X of
    distribution D``, ``--leader PATH``), its version and how to make one (None for the paper's modes)."""

    name: str
    source: str
    version: str
    factory: Callable[[], Any] | None = field(default=None, compare=False)

    @property
    def is_paper(self) -> bool:
        return self.factory is None

    def as_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "version": self.version, "paper": self.is_paper}


def _load_class(path: str, what: str) -> Any:
    module_name, sep, attr = path.partition(":")
    if not sep or not module_name or not attr:
        raise LeaderError(f"{what} {path!r} is not of the form package.module:Class")
    try:
        module = importlib.import_module(module_name)
    except Exception as err:  # noqa: BLE001 - any import failure is the user's to fix
        raise LeaderError(f"{what} {path!r} does not import: {type(err).__name__}: {err}") from None
    obj = module
    for part in attr.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise LeaderError(f"{what} {path!r}: module {module_name} has no {attr}")
    return obj


def _version_of(obj: Any, dist_version: str | None) -> str:
    v = getattr(obj, "version", None) or dist_version
    if not v:
        name = getattr(obj, "__module__", None)
        mod = importlib.import_module(name) if name else None
        v = getattr(mod, "__version__", None)
    return str(v) if v else "unknown"


def _name_of(obj: Any, path: str, what: str) -> str:
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name.strip():
        raise LeaderError(f"{what} {path!r} has no name (a class attribute name: str)")
    return name


# Installed entry points that do not import, by entry-point name: skipped in the list of leaders, named
# when asked for (find_leader), so that one broken package does not stop everything else.
BROKEN_ENTRY_POINTS: dict[str, str] = {}


def leader_paths_from_env() -> list[str]:
    return [p.strip() for p in os.environ.get(ENV_VAR, "").split(",") if p.strip()]


def add_leader_paths(paths: list[str] | tuple[str, ...]) -> None:
    """Make leaders not installed known to this process and its children (``--leader``); each path is
    checked (it imports, its class has a name, no two leaders share one) before it is kept."""
    known = leader_paths_from_env()
    new = [p for p in paths if p not in known]
    if not new:
        return
    available_leaders(extra_paths=known + new)  # raises LeaderError naming the path or both sources
    os.environ[ENV_VAR] = ",".join(known + new)


def _installed_key() -> tuple:
    """What the installed entry points depend on: the import path's folders and when each last changed (an
    install or uninstall adds or removes a folder or a .pth file in one of them)."""
    key = []
    for entry in sys.path:
        try:
            key.append((entry, os.stat(entry or ".").st_mtime_ns))
        except OSError:
            key.append((entry, None))
    return tuple(key)


def _installed_leaders() -> list[LeaderSpec]:
    """The leaders of the installed entry points of ``tankside.leaders`` (those that do not import go to
    BROKEN_ENTRY_POINTS). Scanning the installed distributions costs about 5 ms, and the panel's vocabulary
    and every experiment's check ask for them: scanned again only when the import path's folders change."""
    return _scan_installed(_installed_key())


@functools.lru_cache(maxsize=1)
def _scan_installed(_key: tuple) -> list[LeaderSpec]:
    from importlib.metadata import entry_points

    specs = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        what = f"entry point {ep.name} = {ep.value}" + (f" of {dist.name}" if dist is not None else "")
        try:
            cls = _load_class(ep.value, f"the {what}")
        except LeaderError as err:  # an installed plug-in that is broken must not stop the paper's modes
            BROKEN_ENTRY_POINTS[ep.name] = str(err)
            continue
        specs.append(LeaderSpec(_name_of(cls, ep.value, what), what,
                                _version_of(cls, dist.version if dist is not None else None), cls))
    return specs


def available_leaders(extra_paths: list[str] | None = None) -> dict[str, LeaderSpec]:
    """Every leader by name: the paper's modes, the installed entry points of ``tankside.leaders`` and the
    import paths of ``TANKSIDE_LEADERS`` (or ``extra_paths``). Two leaders with one name: LeaderError
    naming both sources."""
    from controller import __version__

    specs: dict[str, LeaderSpec] = {m: LeaderSpec(m, "paper", __version__) for m in MODES}

    def add(spec: LeaderSpec) -> None:
        old = specs.get(spec.name)
        if old is not None and old.source != spec.source:
            raise LeaderError(f"two leaders are named {spec.name!r}: {old.source} and {spec.source}")
        specs[spec.name] = spec

    for spec in _installed_leaders():
        add(spec)
    for path in leader_paths_from_env() if extra_paths is None else extra_paths:
        cls = _load_class(path, "--leader")
        add(LeaderSpec(_name_of(cls, path, "--leader"), f"--leader {path}", _version_of(cls, None), cls))
    return specs


def leader_names() -> list[str]:
    return list(available_leaders())


def control_leader_names() -> list[str]:
    """The leaders an experiment may compare with the competent robot: every one but ``competent``."""
    return [n for n in available_leaders() if n != Mode.COMPETENT]


def find_leader(name: str) -> LeaderSpec:
    specs = available_leaders()
    spec = specs.get(name)
    if spec is None and name in BROKEN_ENTRY_POINTS:
        raise LeaderError(BROKEN_ENTRY_POINTS[name])
    if spec is None:
        raise LeaderError(f"unknown mode {name!r}: no leader of that name; known: {', '.join(specs)}")
    return spec


def is_paper_mode(name: str | None) -> bool:
    return name in MODES


def make_plugin(spec: LeaderSpec) -> Any:
    """A new instance of a plug-in leader, checked against the interface."""
    leader = spec.factory()
    for attr in ("reset", "step"):
        if not callable(getattr(leader, attr, None)):
            raise LeaderError(f"leader {spec.name!r} ({spec.source}) has no method {attr}")
    return leader


# -- safety ----------------------------------------------------------------------------------------------
def max_speed_cap_cm_s(cfg) -> float:
    """The paper's highest speed cap: the approach cap at carefulness 0 (docs/method.md §5)."""
    from controller.behaviour.approach import approach_speed_cap_cm_s

    a = cfg.approach
    return approach_speed_cap_cm_s(0.0, a.v_max_cm_s, a.speed_base, a.speed_normaliser)


def default_speed_cap_cm_s(cfg) -> float:
    """A plug-in's cap when it names none: the paper's lead cap (docs/method.md §6)."""
    from controller.behaviour.lead import lead_speed_cap_cm_s

    return lead_speed_cap_cm_s(cfg.approach.v_max_cm_s, cfg.lead.speed_factor, cfg.approach.speed_normaliser)


def check_command(cmd: Any, half_width_cm: float, half_height_cm: float, margin_cm: float,
                  default_cap_cm_s: float, max_cap_cm_s: float) -> tuple[tuple[float, float] | None, float, str | None]:
    """(target, speed cap, problem): a target inside the tank (docs/method.md §1) is clamped ``margin_cm``
    inside the walls as the paper's are; the cap is at most ``max_cap_cm_s``. ``problem`` (a sentence) when
    the command is not a Command, its target is not two finite numbers or lies outside the tank."""
    if type(cmd) is not Command and not isinstance(cmd, Command):
        return None, 0.0, f"step returned {type(cmd).__name__}, not a Command"
    target = cmd.target_xy_cm
    cap = cmd.speed_cap_cm_s
    if cap is None:
        cap = default_cap_cm_s
    elif type(cap) is not float:
        try:
            cap = float(cap)
        except (TypeError, ValueError):
            return None, 0.0, f"speed cap {cmd.speed_cap_cm_s!r} is not a number"
    if not cap >= 0.0:  # NaN too
        return None, 0.0, f"speed cap {cap!r} cm/s is not a non-negative number"
    if cap > max_cap_cm_s:
        cap = max_cap_cm_s
    if target is None:
        return None, cap, None
    try:
        x, y = target
        x = float(x)
        y = float(y)
    except (TypeError, ValueError):
        return None, 0.0, f"target {target!r} is not two numbers (x_cm, y_cm)"
    if not (-half_width_cm <= x <= half_width_cm and -half_height_cm <= y <= half_height_cm):  # NaN too
        if x != x or y != y or math.isinf(x) or math.isinf(y):
            return None, 0.0, f"target ({x}, {y}) is not finite"
        return None, 0.0, (f"target ({x:.1f}, {y:.1f}) cm lies outside the tank "
                           f"(|x| <= {half_width_cm:g}, |y| <= {half_height_cm:g})")
    lx = half_width_cm - margin_cm
    ly = half_height_cm - margin_cm
    return (lx if x > lx else -lx if x < -lx else x, ly if y > ly else -ly if y < -ly else y), cap, None


class _CollectorTime:
    """Seconds spent in Python's garbage collector so far (gc.callbacks): a collection that happens to run
    inside a leader's step is the process's, not the leader's."""

    def __init__(self) -> None:
        self.total_s = 0.0
        self._t0 = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
        else:
            self.total_s += time.perf_counter() - self._t0


_COLLECTOR = _CollectorTime()
gc.callbacks.append(_COLLECTOR)


class StepGuard:
    """Calls a leader's step and says why it must end the trial: an exception, or a step over the budget.

    Over budget (docs/leaders.md "Safety"): the step used more than ``budget_s`` of its thread's CPU time
    (Python's garbage collector's time taken off), or its wall time was over ``budget_s`` without that
    CPU (it waited: slept, blocked on I/O) in every step for ``WAIT_WINDOW_S``, or for longer than
    ``WAIT_WINDOW_S`` once. A wait of a few steps does not count: pre-emption by another process, or
    another thread of the process holding the interpreter lock (Dask's worker, the track writer), is no
    fault of the leader (measured: up to 72 ms on a loaded machine). Per step this costs one reading of
    the thread's CPU clock and two of the wall clock."""

    def __init__(self, budget_s: float = STEP_BUDGET_S) -> None:
        self.budget_s = budget_s
        self.slowest_s = 0.0
        self.late_steps = 0  # consecutive steps that waited beyond the budget

    def call(self, step: Callable[[LeaderObservation], Any], obs: LeaderObservation) -> tuple[Any, str | None]:
        clock = time.perf_counter
        cpu0 = time.thread_time()
        gc0 = _COLLECTOR.total_s
        t0 = clock()
        try:
            cmd = step(obs)
        except Exception as err:  # noqa: BLE001 - the leader's fault ends the trial, it never crashes the loop
            return None, f"the leader raised {type(err).__name__}: {err}"
        wall = clock() - t0
        budget = self.budget_s
        if wall <= budget:
            self.late_steps = 0
            return cmd, None
        in_gc = _COLLECTOR.total_s - gc0
        cpu = time.thread_time() - cpu0 - in_gc
        wall -= in_gc
        if wall > self.slowest_s:
            self.slowest_s = wall
        if cpu > budget:
            return None, f"the leader's step took {1000 * wall:.1f} ms (budget {1000 * budget:.0f} ms)"
        if wall > budget:
            self.late_steps += 1
            if self.late_steps * budget >= WAIT_WINDOW_S or wall > WAIT_WINDOW_S:
                return None, (f"the leader's step waited {1000 * wall:.1f} ms (budget {1000 * budget:.0f} ms)")
        else:
            self.late_steps = 0
        return cmd, None

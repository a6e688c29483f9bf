"""The real tracks for the tests: the full files when they are next to the checkout, a compact reference otherwise.

The real tracks are the RoboFish lab's published recordings (robofish track format 1.0): ``live-pairs/``
(eight recordings of two female guppies, 25 Hz) and ``robot-trials/`` (one RoboFish trial, 20 Hz). A
checkout does not contain them. Tests that use them look for them in the folder ``shared/data`` next to
the checkout (``real_data``) and otherwise use what the repository keeps:

- ``tests/support/data/reference_live_pairs.json`` and ``tests/support/data/reference_robot_trial.json``: figures derived
  from the files by ``benchmarks/make_reference.py`` (the distributions' quantiles, the files' layouts,
  the robot trial's summary), not the files;
- stand-in files written here with h5py in the same layouts (entity names, categories, rates, frames),
  whose contents are drawn from those figures (``write_stand_in_pair``, ``write_stand_in_robot_trial``).

Set ``TANKSIDE_NO_SHARED_DATA=1`` to hide the full files and run the fallbacks, as on a plain clone:

    TANKSIDE_NO_SHARED_DATA=1 .venv/bin/python -m pytest -q tests/controller/sim/test_calibration.py
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import h5py
import numpy as np

REPO = Path(__file__).resolve().parents[2]
FULL_DATA = REPO.parent / "shared" / "data"
REFERENCE = Path(__file__).resolve().parent / "data"
HIDE_ENV = "TANKSIDE_NO_SHARED_DATA"


def real_data(folder: str) -> list[Path]:
    """The real track files of ``folder`` ("live-pairs" or "robot-trials"); [] when absent or hidden."""
    if os.environ.get(HIDE_ENV, "") not in ("", "0"):
        return []
    d = FULL_DATA / folder
    return sorted(d.glob("*.hdf5")) if d.is_dir() else []


def live_pairs_reference() -> dict:
    return json.loads((REFERENCE / "reference_live_pairs.json").read_text())


def robot_trial_reference() -> dict:
    return json.loads((REFERENCE / "reference_robot_trial.json").read_text())


def write_robofish(path: Path, rate_hz: float, entities: dict[str, tuple[str, np.ndarray, np.ndarray]],
                   attrs: dict | None = None) -> Path:
    """A robofish 1.0 file as the lab's tools write it (no /tankside): name -> (category, positions, orientations)."""
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = np.array([1, 0], np.int32)
        f.attrs["format_url"] = "https://git.imp.fu-berlin.de/bioroboticslab/robofish/track_format/-/releases/1.0"
        f.attrs["world_size_cm"] = np.array([100, 100], np.float32)
        for k, v in (attrs or {}).items():
            f.attrs[k] = v
        s = f.create_group("samplings")
        s.attrs["default"] = f"{rate_hz:g} hz"
        s.create_group(f"{rate_hz:g} hz").attrs["frequency_hz"] = np.float32(rate_hz)
        for name, (category, pos, ori) in entities.items():
            g = f.create_group(f"entities/{name}")
            g.attrs["category"] = category
            g["positions"] = np.asarray(pos, np.float32)
            g["orientations"] = np.asarray(ori, np.float32)
    return path


def _from_quantiles(q: list[float], rng: np.random.Generator, n: int) -> np.ndarray:
    """n draws from the distribution the midpoint quantiles ``q`` stand for (linear between them)."""
    qs = np.asarray(q, dtype=np.float64)
    u = rng.uniform(0.0, 1.0, n) * len(qs) - 0.5
    return np.interp(u, np.arange(len(qs)), qs)


def _swim(speed_cm_s: np.ndarray, turn_deg: np.ndarray, dt: float, start: tuple[float, float, float],
          half_cm: float = 47.0) -> tuple[np.ndarray, np.ndarray]:
    """Positions and headings of a fish stepping with the given speeds and heading changes; at a wall
    the heading is mirrored so the fish stays inside."""
    n = len(speed_cm_s)
    pos = np.empty((n, 2))
    head = np.empty(n)
    x, y, h = start
    for k in range(n):
        if k:
            h += math.radians(turn_deg[k])
            nx, ny = x + speed_cm_s[k] * dt * math.cos(h), y + speed_cm_s[k] * dt * math.sin(h)
            if abs(nx) > half_cm:
                h = math.pi - h
            if abs(ny) > half_cm:
                h = -h
            x, y = x + speed_cm_s[k] * dt * math.cos(h), y + speed_cm_s[k] * dt * math.sin(h)
        pos[k] = x, y
        head[k] = h
    return pos, head


def _unit(h: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(h), np.sin(h)], axis=1)


def write_stand_in_pair(path: Path, layout: dict, ref: dict, seed: int) -> Path:
    """A live-pair file in the layout of a real one: two fish whose speeds and heading changes per step are
    drawn from the reference distributions (so ``tankside evaluate`` must find those distributions again)."""
    rng = np.random.default_rng(seed)
    n, rate = int(layout["n_frames"]), float(layout["frequency_hz"])
    q = ref["quantities"]
    entities = {}
    for name, category in layout["entities"]:
        speed = _from_quantiles(q["speed"]["quantiles"], rng, n)
        turn = _from_quantiles(q["heading_change"]["quantiles"], rng, n)
        start = (rng.uniform(-30, 30), rng.uniform(-30, 30), rng.uniform(-math.pi, math.pi))
        pos, head = _swim(speed, turn, 1.0 / rate, start)
        entities[name] = (category, pos, _unit(head))
    return write_robofish(path, rate, entities, {"num_frames": n})


def write_stand_in_robot_trial(path: Path, ref: dict, seed: int = 0, follow_s: tuple[float, float] = (60.0, 300.0),
                               jitter_cm: float = 0.05) -> Path:
    """A robot trial in the layout of the real one (20 Hz, "fish_1" and "robot_1", no phase record).

    The robot circles (radius 30 cm, 10 cm/s). During ``follow_s`` the fish swims 6 cm behind it on the
    circle; otherwise it rests near the centre, drifting slowly, with bursts of swimming at speeds drawn
    from the real fish's speed quantiles. Its positions carry tracking jitter and its orientations are
    the naive direction of motion frame by frame, as in the real file (so they flip head and tail).
    """
    rng = np.random.default_rng(seed)
    layout = ref["file"]
    n, rate = int(layout["n_frames"]), float(layout["frequency_hz"])
    dt = 1.0 / rate
    t = np.arange(n) * dt
    radius, speed = 30.0, 10.0
    w = speed / radius
    robot = np.stack([radius * np.cos(w * t), radius * np.sin(w * t)], axis=1)
    robot_h = w * t + math.pi / 2
    # outside the following: rest (0.3 cm/s) and swim (real speeds) in alternating stretches of 2-8 s
    v = np.full(n, 0.3)
    k = 0
    while k < n:
        m = int(rng.uniform(2, 8) * rate)
        if rng.uniform() < 0.5:
            v[k:k + m] = _from_quantiles(ref["fish_speed_quantiles_cm_s"], rng, 1)[0]
        k += m
    turn = rng.normal(0.0, 3.0, n)
    wander, _ = _swim(v, turn, dt, (0.0, -10.0, 0.0), half_cm=20.0)
    fish = wander.copy()
    on = (t >= follow_s[0]) & (t < follow_s[1])
    lag = 6.0 / radius
    fish[on] = np.stack([radius * np.cos(w * t[on] - lag), radius * np.sin(w * t[on] - lag)], axis=1)
    # join the circle and leave it smoothly (2 s each way)
    for a, b in ((follow_s[0] - 2.0, follow_s[0]), (follow_s[1], follow_s[1] + 2.0)):
        sel = (t >= a) & (t < b)
        if sel.any():
            s = (t[sel] - a) / (b - a)
            circle = np.stack([radius * np.cos(w * t[sel] - lag), radius * np.sin(w * t[sel] - lag)], axis=1)
            mix = s[:, None] if a < follow_s[0] else 1.0 - s[:, None]
            fish[sel] = (1.0 - mix) * wander[sel] + mix * circle
    fish = fish + rng.normal(0.0, jitter_cm, fish.shape)
    d = np.diff(fish, axis=0)
    naive = np.concatenate(([0.0], np.arctan2(d[:, 1], d[:, 0])))
    return write_robofish(path, rate, {"fish_1": ("fish", fish, _unit(naive)),
                                       "robot_1": ("robot", robot, _unit(robot_h))})

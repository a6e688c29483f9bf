"""A trial's steps as the track file's columns (docs/track-format.md), one rule for both ends that keep
them: the file's writer (writing.py) and the rows kept in memory (controller/memory_track.py).
"""

from __future__ import annotations

import numpy as np

from controller.trial_log import StepRow
from controller.tracks.format import jsonable, software_version

_NAN = float("nan")
_NAN2 = (_NAN, _NAN)


def check_track(fish_names: list[str], dt_s: float) -> None:
    """A track holds at least one fish and has a positive step (ValueError otherwise)."""
    if not fish_names:
        raise ValueError("a track needs at least one fish")
    if dt_s <= 0:
        raise ValueError("dt_s must be positive")


def track_parameters(attrs: dict) -> dict:
    """The trial's parameters as stored with its track: JSON values, the software version added;
    ``world_size_cm`` is not among them (it is a root attribute of the file)."""
    params = {k: jsonable(v) for k, v in attrs.items() if k != "world_size_cm"}
    params.setdefault("software_version", software_version())
    return params


def scalar_columns(recs: list[StepRow]) -> dict[str, np.ndarray]:
    """The per-step scalars of /tankside (format.SCALAR_DTYPES) of the steps ``recs``."""
    nan = _NAN
    return {
        "t_s": np.array([r.t_s for r in recs], dtype=np.float64),
        "trial_time_s": np.array([nan if r.trial_time_s is None else r.trial_time_s for r in recs],
                                 dtype=np.float64),
        "stage": np.array([r.stage for r in recs], dtype=np.int8),  # IntEnum values
        "phase": np.array([r.phase for r in recs], dtype=np.int8),
        "carefulness": np.array([r.carefulness for r in recs], dtype=np.float64),
        "avoidance_score": np.array([r.avoidance_score for r in recs], dtype=np.float64),
        "follow_score": np.array([r.follow_score for r in recs], dtype=np.float64),
        "quality": np.array([r.quality for r in recs], dtype=np.float64),
    }


def target_column(recs: list[StepRow]) -> np.ndarray:
    """(n, 2) robot targets in cm, NaN where the robot holds still (float64; the file keeps float32)."""
    return np.array([_NAN2 if r.target_cm is None else r.target_cm for r in recs], dtype=np.float64).reshape(-1, 2)


def pose_columns(poses: list) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) positions and (n, 2) (cos, sin) orientations of Pose-or-None, NaN for None (float64; the
    file keeps float32)."""
    nan = _NAN
    x = np.array([nan if p is None else p.x_cm for p in poses], dtype=np.float64)
    y = np.array([nan if p is None else p.y_cm for p in poses], dtype=np.float64)
    h = np.array([nan if p is None else p.heading_rad for p in poses], dtype=np.float64)
    return np.stack([x, y], axis=1), np.stack([np.cos(h), np.sin(h)], axis=1)

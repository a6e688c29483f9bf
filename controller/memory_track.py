"""A trial's track kept in memory: the same rows as a track file (docs/method.md §10), without the file.

:class:`MemoryTrack` has the interface of :class:`controller.tracks.TrackWriter` (``append``, ``add_event``,
``set_attr``, ``flush``, ``close``) and, at the end, gives the :class:`controller.tracks.Track` that
``read_track`` would return for the file the writer would have written: positions, orientations and the
robot target rounded to float32 as the file stores them, the per-step scalars in the file's dtypes, the
events and the parameters as JSON gives them back. So ``summarise(memory_track.track(), cfg)`` is the
summary of the track file, number for number, at no HDF5 cost (in-silico studies, ``tankside insilico``
without ``--out-dir``). Truth poses are not kept (the summary does not use them).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from controller.record import PHASE_NAMES, STAGE_NAMES, Event, StepRecord
from controller.tracks.format import Entity, Track, jsonable, software_version

_NAN = float("nan")


@functools.cache
def _version() -> str:
    return software_version()  # importlib.metadata: a few ms, once per process


def _pose_columns(poses: list) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2) positions and (T, 2) (cos, sin) orientations as the file holds them (float32, NaN for None),
    returned as float64 like the reader does."""
    x = np.array([_NAN if p is None else p.x_cm for p in poses], dtype=np.float64)
    y = np.array([_NAN if p is None else p.y_cm for p in poses], dtype=np.float64)
    h = np.array([_NAN if p is None else p.heading_rad for p in poses], dtype=np.float64)
    pos = np.stack([x, y], axis=1).astype(np.float32).astype(np.float64)
    ori = np.stack([np.cos(h), np.sin(h)], axis=1).astype(np.float32).astype(np.float64)
    return pos.reshape(-1, 2), ori.reshape(-1, 2)


class MemoryTrack:
    """Collects a trial's steps like TrackWriter; :meth:`track` returns what reading its file would give."""

    def __init__(self, *, fish_names: list[str], robot_name: str | None, dt_s: float, attrs: dict,
                 truth: bool = False, path: str | Path = "<memory>") -> None:
        if not fish_names:
            raise ValueError("a track needs at least one fish")
        if dt_s <= 0:
            raise ValueError("dt_s must be positive")
        self.path = Path(path)
        self.fish_names = list(fish_names)
        self.robot_name = robot_name
        self.dt_s = float(dt_s)
        self._recs: list[StepRecord] = []
        self._events: list[Event] = []
        self._params = {k: jsonable(v) for k, v in attrs.items() if k != "world_size_cm"}
        self._params.setdefault("software_version", _version())
        self.summary: dict | None = None
        self._closed = False

    @property
    def n_written(self) -> int:
        return len(self._recs)

    def append(self, rec: StepRecord) -> None:
        self._recs.append(rec)

    def add_event(self, ev: Event) -> None:
        self._events.append(Event(float(ev.t_s), str(ev.type), str(ev.text)))

    def set_attr(self, key: str, value) -> None:
        if key != "world_size_cm":
            self._params[key] = jsonable(value)

    def flush(self) -> None:
        pass

    def close(self, summary: dict | None = None) -> None:
        if summary is not None:
            self.summary = summary
        self._closed = True

    def __enter__(self) -> "MemoryTrack":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def track(self) -> Track:
        """The Track of the rows so far, as ``read_track`` gives it for the written file."""
        recs = self._recs
        hz = float(np.float32(1.0 / self.dt_s))  # the file stores the frequency as float32
        entities: dict[str, Entity] = {}
        for i, name in enumerate(self.fish_names):
            pos, ori = _pose_columns([r.fish[i] if i < len(r.fish) else None for r in recs])
            entities[name] = Entity(name, "fish", pos, ori)
        if self.robot_name is not None:
            pos, ori = _pose_columns([r.robot for r in recs])
            entities[self.robot_name] = Entity(self.robot_name, "robot", pos, ori)
        tankside = {
            "t_s": np.array([r.t_s for r in recs], dtype=np.float64),
            "trial_time_s": np.array([_NAN if r.trial_time_s is None else r.trial_time_s for r in recs],
                                     dtype=np.float64),
            "stage": np.array([r.stage for r in recs], dtype=np.int8),
            "phase": np.array([r.phase for r in recs], dtype=np.int8),
            "carefulness": np.array([r.carefulness for r in recs], dtype=np.float64),
            "avoidance_score": np.array([r.avoidance_score for r in recs], dtype=np.float64),
            "follow_score": np.array([r.follow_score for r in recs], dtype=np.float64),
            "quality": np.array([r.quality for r in recs], dtype=np.float64),
            "robot_target": np.array([(_NAN, _NAN) if r.target_cm is None else r.target_cm for r in recs],
                                     dtype=np.float32).reshape(-1, 2),
        }
        return Track(
            path=self.path,
            frequency_hz=hz,
            entities=entities,
            tankside=tankside,
            value_names={"phase": list(PHASE_NAMES), "stage": list(STAGE_NAMES)},
            events=list(self._events),
            params=json.loads(json.dumps(self._params)),
            summary=self.summary,
            attrs={"num_frames": len(recs)},
        )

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

import json
from pathlib import Path

import numpy as np

from controller.trial_log import PHASE_NAMES, STAGE_NAMES, Event, StepRow
from controller.tracks.columns import check_track, pose_columns, scalar_columns, target_column, track_parameters
from controller.tracks.format import Entity, Track, jsonable


def _as_stored(a: np.ndarray) -> np.ndarray:
    """The values as the file holds them (float32), returned as float64 like the reader does."""
    return a.astype(np.float32).astype(np.float64)


class MemoryTrack:
    """Collects a trial's steps like TrackWriter; :meth:`track` returns what reading its file would give."""

    disk_problem = failure = None  # no disk that could refuse the steps (TrackWriter's state)

    def __init__(self, *, fish_names: list[str], robot_name: str | None, dt_s: float, attrs: dict,
                 truth: bool = False, path: str | Path = "<memory>") -> None:
        check_track(fish_names, dt_s)
        self.path = Path(path)
        self.fish_names = list(fish_names)
        self.robot_name = robot_name
        self.dt_s = float(dt_s)
        self._recs: list[StepRow] = []
        self._events: list[Event] = []
        self._params = track_parameters(attrs)
        self.summary: dict | None = None
        self._closed = False

    @property
    def n_written(self) -> int:
        return len(self._recs)

    def append(self, rec: StepRow) -> None:
        self._recs.append(rec)

    def add_event(self, ev: Event) -> None:
        self._events.append(Event(float(ev.t_s), str(ev.type), str(ev.text), prompt_kind=ev.prompt_kind,
                                  stage=ev.stage, end_reason=ev.end_reason))

    def set_attr(self, key: str, value) -> None:
        if key != "world_size_cm":
            self._params[key] = jsonable(value)

    def flush(self) -> bool:
        return True

    def take_news(self) -> None:
        return None

    def storage_state(self) -> None:
        return None

    def close(self, summary: dict | None = None) -> None:
        if summary is not None:
            self.summary = summary
        self._closed = True

    def __enter__(self) -> "MemoryTrack":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def memory_track(self) -> Track:
        """The trial's steps as a Track without a file (TrackWriter's answers None): what ``track`` gives."""
        return self.track()

    def track(self) -> Track:
        """The Track of the rows so far, as ``read_track`` gives it for the written file."""
        recs = self._recs
        hz = float(np.float32(1.0 / self.dt_s))  # the file stores the frequency as float32
        entities: dict[str, Entity] = {}
        for i, name in enumerate(self.fish_names):
            pos, ori = pose_columns([r.fish[i] if i < len(r.fish) else None for r in recs])
            entities[name] = Entity(name, "fish", _as_stored(pos), _as_stored(ori))
        if self.robot_name is not None:
            pos, ori = pose_columns([r.robot for r in recs])
            entities[self.robot_name] = Entity(self.robot_name, "robot", _as_stored(pos), _as_stored(ori))
        tankside = scalar_columns(recs)
        tankside["robot_target"] = target_column(recs).astype(np.float32)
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

"""Write a trial's track file as it runs (the layout: controller/tracks/format.py, docs/track-format.md).

Crash safety: rows are kept in memory (a list of tuples, ~0.1 us per step) and written to HDF5 only in
``flush``, which runs at least every ``flush_interval_s`` of wall-clock time (and when the buffer is
large). Between two flushes the library is not touched at all, so the file on disk is always the state of
the last flush: a killed process loses at most the last interval and the file still opens.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import h5py
import numpy as np

from controller.record import PHASE_NAMES, STAGE_NAMES, Event, StepRecord
from controller.tracks.columns import check_track, pose_columns, scalar_columns, target_column, track_parameters
from controller.tracks.format import EVENT_DTYPE, FORMAT_URL, FORMAT_VERSION, SCALAR_DTYPES, jsonable

_MAX_BUFFER_ROWS = 4096
_CHUNK_ROWS = 1024
_monotonic = time.monotonic


def _put(d: h5py.Dataset, n0: int, n1: int, values: np.ndarray) -> None:
    # The flush runs inside a control step once a second. h5py's low-level calls, the same as
    # Dataset.resize + write_direct without their Python overhead:
    # ~75 us instead of ~210 us per dataset, a flush of 25 steps 1.3 ms instead of 3.6 ms (17 datasets).
    values = np.ascontiguousarray(values, dtype=d.dtype)
    dsid = d.id
    tail = values.shape[1:]
    dsid.set_extent((n1,) + tail)
    space = dsid.get_space()
    space.select_hyperslab((n0,) + (0,) * len(tail), values.shape)
    dsid.write(h5py.h5s.create_simple(values.shape), space, values)


def _put_poses(pair: tuple, n0: int, n1: int, poses: list) -> None:
    """Write rows n0:n1 of an entity's (positions, orientations) datasets from a list of poses."""
    pos, ori = pose_columns(poses)
    _put(pair[0], n0, n1, pos)
    _put(pair[1], n0, n1, ori)


def _h5_attr(v):
    """A value HDF5 can hold as an attribute: numbers, strings, flat lists of them; else JSON text."""
    if v is None:
        return "null"
    if isinstance(v, (bool, int, float, str, np.generic)):
        return v
    if isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        return np.asarray(v)
    if isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v):
        return np.asarray(v, dtype=h5py.string_dtype("utf-8"))
    return json.dumps(jsonable(v))


class TrackWriter:
    """Write a trial's track file as it runs (the layout: controller/tracks/format.py).

    ``attrs`` are the trial's parameters (mode, seed(s), config as TOML text, ...); they go to the
    /tankside group's attributes and, all together, to its ``parameters_json`` attribute. A
    ``world_size_cm`` entry, if given, sets the root attribute instead (default 100 x 100).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        fish_names: list[str],
        robot_name: str | None,
        dt_s: float,
        attrs: dict,
        truth: bool = False,
        flush_interval_s: float = 1.0,
    ) -> None:
        check_track(fish_names, dt_s)
        self.path = Path(path)
        self.fish_names = list(fish_names)
        self.robot_name = robot_name
        self.dt_s = float(dt_s)
        self.truth = bool(truth)
        self.flush_interval_s = float(flush_interval_s)
        self.n_written = 0
        self._recs: list[StepRecord] = []
        self._events: list[tuple] = []
        self._closed = False
        self._nf = len(self.fish_names)
        self._has_robot = robot_name is not None
        self._last_flush = _monotonic()
        self._params = track_parameters(attrs)
        world = attrs.get("world_size_cm", (100.0, 100.0))

        self._f = h5py.File(self.path, "w")
        f = self._f
        f.attrs["format_version"] = np.asarray(FORMAT_VERSION, dtype=np.int32)
        f.attrs["format_url"] = FORMAT_URL
        f.attrs["world_size_cm"] = np.asarray(world, dtype=np.float32)
        hz = 1.0 / self.dt_s
        sname = f"{hz:g} hz"
        s = f.create_group("samplings")
        s.attrs["default"] = sname
        s.create_group(sname).attrs["frequency_hz"] = np.float32(hz)

        def pose_datasets(parent: h5py.Group, name: str, category: str | None) -> tuple:
            g = parent.create_group(name)
            if category:
                g.attrs["category"] = category
            return tuple(
                g.create_dataset(key, shape=(0, 2), maxshape=(None, 2), dtype="<f4", chunks=(_CHUNK_ROWS, 2))
                for key in ("positions", "orientations")
            )

        ents = f.create_group("entities")
        self._fish_ds = [pose_datasets(ents, n, "fish") for n in self.fish_names]
        self._robot_ds = pose_datasets(ents, robot_name, "robot") if self._has_robot else None
        ts = f.create_group("tankside")
        self._ts = ts
        self._scalar_ds = {
            key: ts.create_dataset(key, shape=(0,), maxshape=(None,), dtype=dt, chunks=(_CHUNK_ROWS,))
            for key, dt in SCALAR_DTYPES.items()
        }
        ts["phase"].attrs["values"] = np.asarray(PHASE_NAMES, dtype=h5py.string_dtype("utf-8"))
        ts["stage"].attrs["values"] = np.asarray(STAGE_NAMES, dtype=h5py.string_dtype("utf-8"))
        ts["t_s"].attrs["unit"] = "s since the first sample"
        ts["trial_time_s"].attrs["unit"] = "s since the trial clock started; NaN before"
        self._target_ds = ts.create_dataset("robot_target", shape=(0, 2), maxshape=(None, 2), dtype="<f4",
                                            chunks=(_CHUNK_ROWS, 2))
        self._target_ds.attrs["unit"] = "cm; NaN when the robot holds still"
        self._truth_fish_ds: list[tuple] = []
        self._truth_robot_ds = None
        if self.truth:
            tg = ts.create_group("truth")
            self._truth_fish_ds = [pose_datasets(tg, n, None) for n in self.fish_names]
            self._truth_robot_ds = pose_datasets(tg, robot_name, None) if self._has_robot else None
        self._ev_ds = ts.create_dataset("events", shape=(0,), maxshape=(None,), dtype=EVENT_DTYPE,
                                        chunks=(256,))
        self._write_params()
        f.flush()

    # -- per step --------------------------------------------------------------------------------
    def append(self, rec: StepRecord) -> None:
        """Buffer one step (keeps a reference: do not mutate ``rec`` afterwards); flushes when the
        wall-clock interval has passed. The columns are built in ``flush``, vectorised over the buffer."""
        recs = self._recs
        recs.append(rec)
        if len(recs) >= _MAX_BUFFER_ROWS or _monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def add_event(self, ev: Event) -> None:
        self._events.append((float(ev.t_s), str(ev.type), str(ev.text)))

    def set_attr(self, key: str, value) -> None:
        """Add or change one parameter (stored at the next flush, e.g. the body size after the trial)."""
        if key == "world_size_cm":
            self._f.attrs["world_size_cm"] = np.asarray(value, dtype=np.float32)
            return
        self._params[key] = jsonable(value)
        self._params_dirty = True

    # -- disk ------------------------------------------------------------------------------------
    def _write_params(self) -> None:
        ts = self._ts
        for k, v in self._params.items():
            ts.attrs[k] = _h5_attr(v)
        ts.attrs["parameters_json"] = json.dumps(self._params)
        self._params_dirty = False

    def flush(self) -> None:
        """Write the buffered steps and events to the file and flush it to disk."""
        if self._closed:
            return
        recs = self._recs
        if recs:
            self._recs = []
            n0 = self.n_written
            n1 = n0 + len(recs)
            cols = scalar_columns(recs)
            for key, d in self._scalar_ds.items():
                _put(d, n0, n1, cols[key])
            _put(self._target_ds, n0, n1, target_column(recs))
            for i, pair in enumerate(self._fish_ds):
                _put_poses(pair, n0, n1, [r.fish[i] if i < len(r.fish) else None for r in recs])
            if self._robot_ds is not None:
                _put_poses(self._robot_ds, n0, n1, [r.robot for r in recs])
            for i, pair in enumerate(self._truth_fish_ds):
                _put_poses(pair, n0, n1, [r.truth_fish[i] if r.truth_fish and i < len(r.truth_fish) else None
                                          for r in recs])
            if self._truth_robot_ds is not None:
                _put_poses(self._truth_robot_ds, n0, n1, [r.truth_robot for r in recs])
            self.n_written = n1
        if self._events:
            ev = np.array(self._events, dtype=EVENT_DTYPE)
            self._events = []
            m0 = len(self._ev_ds)
            self._ev_ds.resize(m0 + len(ev), axis=0)
            self._ev_ds[m0:] = ev
        if self._params_dirty:
            self._write_params()
        self._f.flush()
        self._last_flush = _monotonic()

    def close(self, summary: dict | None = None) -> None:
        """Flush everything, store the summary (JSON) and the frame count, and close the file."""
        if self._closed:
            return
        self.flush()
        self._f.attrs["num_frames"] = np.int64(self.n_written)
        if summary is not None:
            self._ts.attrs["summary_json"] = json.dumps(jsonable(summary))
        self._f.close()
        self._closed = True

    def __enter__(self) -> "TrackWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

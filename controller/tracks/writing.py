"""Write a trial's track file as it runs (the layout: controller/tracks/format.py, docs/track-format.md).

Crash safety: rows are kept in memory (a list of tuples, ~0.1 us per step) and written to HDF5 only in
``flush``, which runs at least every ``flush_interval_s`` of wall-clock time (and when the buffer is
large). Between two flushes the library is not touched at all, so the file on disk is always the state of
the last flush: a killed process loses at most the last interval and the file still opens.

A full disk: each flush first asks the disk whether it takes the flush's bytes (controller/tracks/disk.py).
If it does not, the file is not touched; the steps and events stay in memory (``disk_problem`` says why,
``backlog_s`` how much) and the flush is retried every ``retry_interval_s`` until the disk takes them,
so nothing is lost. Beyond ``backlog_limit_s`` of steps waiting (default 5 min, 7500 steps at 25 Hz,
about 6 MB), or at ``close`` with the disk still full, ``failure`` holds the trial's end reason in one
line and ``unwritten_track`` everything the trial recorded (the file's rows and those in memory).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TypedDict

import h5py
import numpy as np

from controller.trial_log import PHASE_NAMES, STAGE_NAMES, Event, StepRow
from controller.tracks.columns import check_track, pose_columns, scalar_columns, target_column, track_parameters
from controller.tracks.disk import PROBE_MIN_BYTES, disk_takes, write_problem
from controller.tracks.format import (
    EVENT_DTYPE, FORMAT_URL, FORMAT_VERSION, SCALAR_DTYPES, Track, event_of_row, event_row, jsonable,
)

BACKLOG_LIMIT_S = 300.0  # steps kept in memory while the disk refuses them: 5 min (7500 steps at 25 Hz)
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


class TrackStorageState(TypedDict):
    """The track file's disk while it refuses flushes (the tank's health; docs/api.md): the problem, the
    seconds of track waiting in memory and the most it holds, how far the file is written (s, None before
    the first flush), the failure once the trial must end, and all of it in words for the live page."""

    problem: str
    backlog_s: float
    written_up_to_s: float | None
    limit_s: float
    failure: str | None
    text: str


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
        retry_interval_s: float = 1.0,
        backlog_limit_s: float = BACKLOG_LIMIT_S,
    ) -> None:
        check_track(fish_names, dt_s)
        self.path = Path(path)
        self.fish_names = list(fish_names)
        self.robot_name = robot_name
        self.dt_s = float(dt_s)
        self.truth = bool(truth)
        self.flush_interval_s = float(flush_interval_s)
        self.retry_interval_s = float(retry_interval_s)
        self.backlog_limit_s = float(backlog_limit_s)
        self.n_written = 0
        self.written_up_to_s: float | None = None  # t_s of the last step in the file
        self.disk_problem: str | None = None  # why the last flush could not write (None: it did)
        self.failure: str | None = None  # the trial's end: its steps beyond the bound, or its end, not written
        self.unwritten_track: Track | None = None  # with ``failure`` at close: every step, file and memory
        self._recs: list[StepRow] = []
        self._events: list[tuple] = []
        self._n_events = 0  # rows of the events dataset
        self._broken = False  # an HDF5 flush failed: the file is reopened before the next write
        self._news: str | None = None  # a change of the disk's state, for the trial's event log
        self._closed = False
        self._nf = len(self.fish_names)
        self._has_robot = robot_name is not None
        self._last_flush = self._last_try = _monotonic()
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

        def pose_datasets(parent: h5py.Group, name: str, category: str | None) -> None:
            g = parent.create_group(name)
            if category:
                g.attrs["category"] = category
            for key in ("positions", "orientations"):
                g.create_dataset(key, shape=(0, 2), maxshape=(None, 2), dtype="<f4", chunks=(_CHUNK_ROWS, 2))

        ents = f.create_group("entities")
        for n in self.fish_names:
            pose_datasets(ents, n, "fish")
        if self._has_robot:
            pose_datasets(ents, robot_name, "robot")
        ts = f.create_group("tankside")
        for key, dt in SCALAR_DTYPES.items():
            ts.create_dataset(key, shape=(0,), maxshape=(None,), dtype=dt, chunks=(_CHUNK_ROWS,))
        ts["phase"].attrs["values"] = np.asarray(PHASE_NAMES, dtype=h5py.string_dtype("utf-8"))
        ts["stage"].attrs["values"] = np.asarray(STAGE_NAMES, dtype=h5py.string_dtype("utf-8"))
        ts["t_s"].attrs["unit"] = "s since the first sample"
        ts["trial_time_s"].attrs["unit"] = "s since the trial clock started; NaN before"
        target = ts.create_dataset("robot_target", shape=(0, 2), maxshape=(None, 2), dtype="<f4",
                                   chunks=(_CHUNK_ROWS, 2))
        target.attrs["unit"] = "cm; NaN when the robot holds still"
        if self.truth:
            tg = ts.create_group("truth")
            for n in self.fish_names:
                pose_datasets(tg, n, None)
            if self._has_robot:
                pose_datasets(tg, robot_name, None)
        ts.create_dataset("events", shape=(0,), maxshape=(None,), dtype=EVENT_DTYPE, chunks=(256,))
        self._bind()
        # bytes one step adds to the file: for the disk's probe before a flush
        self._row_bytes = sum(d.dtype.itemsize * (d.shape[1] if len(d.shape) > 1 else 1) for d in self._datasets())
        self._write_params()
        f.flush()

    def _bind(self) -> None:
        """Look up the datasets in the open file (after creating it, and after reopening it)."""
        f = self._f
        ents, ts = f["entities"], f["tankside"]

        def pair(g: h5py.Group) -> tuple:
            return g["positions"], g["orientations"]

        self._ts = ts
        self._fish_ds = [pair(ents[n]) for n in self.fish_names]
        self._robot_ds = pair(ents[self.robot_name]) if self._has_robot else None
        self._scalar_ds = {key: ts[key] for key in SCALAR_DTYPES}
        self._target_ds = ts["robot_target"]
        tg = ts["truth"] if self.truth else None
        self._truth_fish_ds = [pair(tg[n]) for n in self.fish_names] if tg is not None else []
        self._truth_robot_ds = pair(tg[self.robot_name]) if tg is not None and self._has_robot else None
        self._ev_ds = ts["events"]

    def _datasets(self) -> list[h5py.Dataset]:
        pairs = [*self._fish_ds, *self._truth_fish_ds, *(p for p in (self._robot_ds, self._truth_robot_ds) if p)]
        return [*self._scalar_ds.values(), self._target_ds, *(d for p in pairs for d in p)]

    # -- per step --------------------------------------------------------------------------------
    def append(self, rec: StepRow) -> None:
        """Buffer one step (keeps a reference: do not mutate ``rec`` afterwards); flushes when the
        wall-clock interval has passed. The columns are built in ``flush``, vectorised over the buffer."""
        recs = self._recs
        recs.append(rec)
        if self.disk_problem is None:
            if len(recs) >= _MAX_BUFFER_ROWS or _monotonic() - self._last_flush >= self.flush_interval_s:
                self.flush()
        elif _monotonic() - self._last_try >= self.retry_interval_s:
            self.flush()
        if self.disk_problem is not None and self.failure is None and self.backlog_s > self.backlog_limit_s:
            self.failure = self._failure_text()

    # -- the disk's state (read by the loop and, from another thread, by the worker's health reports) ---------
    @property
    def backlog_s(self) -> float:
        """Track time of the steps in memory, not yet in the file (s)."""
        return len(self._recs) * self.dt_s

    def memory_track(self) -> None:
        """None: the steps go to the file (controller.memory_track.MemoryTrack answers with its Track)."""
        return None

    def storage_state(self) -> TrackStorageState | None:
        """None while the disk takes every flush; else what the live page shows (docs/api.md)."""
        problem = self.disk_problem
        if problem is None:
            return None
        backlog = round(self.backlog_s, 2)
        return TrackStorageState(
            problem=problem, backlog_s=backlog, written_up_to_s=self.written_up_to_s, limit_s=self.backlog_limit_s,
            failure=self.failure,
            text=f"{problem.rsplit(f' at {self.path.parent}', 1)[0]}: {backlog:.1f} s of track waiting to be written")

    def take_news(self) -> str | None:
        """Once per change of the disk's state: what changed, in words (an event of the trial's log)."""
        news, self._news = self._news, None
        return news

    def _failure_text(self) -> str:
        upto = self.written_up_to_s
        held = "no step" if upto is None else f"the trial up to t = {upto:.2f} s"
        return f"{self.disk_problem}: the track file holds {held}"

    def add_event(self, ev: Event) -> None:
        self._events.append(event_row(ev))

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

    def flush(self) -> bool:
        """Write the buffered steps and events to the file and flush it to disk. False if the disk did not
        take them: they stay in memory (``disk_problem`` says why) for the next try."""
        if self._closed:
            return self.disk_problem is None
        self._last_try = _monotonic()
        need = PROBE_MIN_BYTES + 2 * (len(self._recs) * self._row_bytes + 300 * len(self._events))
        err: BaseException | None = disk_takes(self.path, need)
        if err is None:
            try:
                if self._broken:  # HDF5 flushes a file again only once it has been closed and reopened
                    self._reopen()
                self._write_buffers()
            except (OSError, RuntimeError) as e:  # the disk filled between the probe and the flush
                err, self._broken = e, True
        if err is not None:
            if self.disk_problem is None:
                self._news = (f"{write_problem(err, self.path.parent)}: the track waits in memory "
                              f"(written up to t = {self.written_up_to_s or 0.0:.2f} s)")
            self.disk_problem = write_problem(err, self.path.parent)
            return False
        if self.disk_problem is not None:
            self._news = f"the data disk takes the track again: written up to t = {self.written_up_to_s or 0.0:.2f} s"
        self.disk_problem = None
        self._last_flush = self._last_try
        return True

    def _reopen(self) -> None:
        for _ in range(2):  # HDF5 reports the earlier failure again on the first try, closed or not
            try:
                self._f.close()  # writes what the failed flush left in HDF5's caches (the disk has room now)
            except Exception:  # noqa: BLE001
                pass
            if not self._f.id.valid:
                break
        if self._f.id.valid:  # HDF5 could not close it (the disk refuses again): reopening it now would crash
            raise OSError("the track file could not be closed to be reopened (HDF5 holds it still)")
        self._f = h5py.File(self.path, "a")
        self._bind()
        self._broken = False

    def _write_buffers(self) -> None:
        """Rows n_written.. and events _n_events.. at their places (so a failed try is simply repeated)."""
        recs = self._recs
        if recs:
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
        events = self._events
        if events:
            m0 = self._n_events
            self._ev_ds.resize(m0 + len(events), axis=0)
            self._ev_ds[m0:] = np.array(events, dtype=EVENT_DTYPE)
        if self._params_dirty:
            self._write_params()
        self._f.flush()
        if recs:
            self.n_written += len(recs)
            self.written_up_to_s = float(recs[-1].t_s)
            self._recs = []
        self._n_events += len(events)
        self._events = []

    def close(self, summary: dict | None = None) -> None:
        """Flush everything, store the summary (JSON) and the frame count, and close the file.

        If the disk still refuses the steps in memory, the file is closed as its last flush left it;
        ``failure`` then says so and ``unwritten_track`` holds every step (file and memory)."""
        if self._closed:
            return
        if self.flush():
            self._f.attrs["num_frames"] = np.int64(self.n_written)
            if summary is not None:
                self._ts.attrs["summary_json"] = json.dumps(jsonable(summary))
            self._f.close()
        else:
            self.failure = self.failure or self._failure_text()
            try:
                self.unwritten_track = None if self._broken else self._with_backlog()
            except (OSError, RuntimeError, KeyError, ValueError):
                self.unwritten_track = None
            try:
                self._f.close()  # HDF5 cannot write its closing bytes: the file stays as the last flush left it
            except Exception:  # noqa: BLE001
                pass
        self._closed = True

    def _with_backlog(self) -> Track:
        """The file's rows (read through the open file) followed by the steps and events in memory."""
        from controller.memory_track import MemoryTrack
        from controller.tracks.reading import read_open_file

        track = read_open_file(self._f, self.path)
        mem = MemoryTrack(fish_names=self.fish_names, robot_name=self.robot_name, dt_s=self.dt_s, attrs={})
        for rec in self._recs:
            mem.append(rec)
        for row in self._events:
            mem.add_event(event_of_row(*row))
        rest = mem.track()
        for name, e in track.entities.items():
            r = rest.entities[name]
            e.positions = np.concatenate([e.positions, r.positions])
            e.orientations = np.concatenate([e.orientations, r.orientations])
        track.tankside = {k: np.concatenate([v, rest.tankside[k].astype(v.dtype)]) if k in rest.tankside else v
                          for k, v in (track.tankside or {}).items()}
        track.truth = None  # the truth poses are not kept in memory beyond the file
        track.events = [*track.events, *rest.events]
        track.params = json.loads(json.dumps(self._params))
        return track

    def __enter__(self) -> "TrackWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def append_events(path, events) -> None:
    """Add events (``controller.trial_log.Event``: t_s, type, text and the typed fields) to a closed track
    file's event log, e.g. the service's record of how a trial really ended after its worker had closed the
    file (docs/track-format.md). Raises OSError or h5py's errors if the file cannot be opened for writing."""
    rows = [event_row(e) for e in events]
    if not rows:
        return
    with h5py.File(path, "r+") as f:
        ds = f["tankside"]["events"]
        if ds.dtype.names != EVENT_DTYPE.names:  # a file from before the typed fields: the fields it has
            keep = [EVENT_DTYPE.names.index(name) for name in ds.dtype.names]
            rows = [tuple(r[i] for i in keep) for r in rows]
        n = ds.shape[0]
        ds.resize(n + len(rows), axis=0)
        ds[n:] = np.array(rows, dtype=ds.dtype)

"""Robofish track files (docs/method.md §10): write one as the trial runs, read any (ours or another tool's).

Layout (robofish track format 1.0 plus one ``/tankside`` group; see docs/track-format.md)::

    / attrs: format_version=[1,0], format_url, world_size_cm, num_frames (at close)
    /samplings                      attr default = "25 hz"
    /samplings/25 hz                attr frequency_hz = 25.0
    /entities/<name>                attr category = "fish" | "robot"
    /entities/<name>/positions      float32 (T, 2) cm, NaN where lost
    /entities/<name>/orientations   float32 (T, 2) (cos, sin) of the heading, NaN where lost
    /tankside                       attrs: the trial's parameters (mode, seed, config TOML, version ...),
                                    parameters_json (all of them), summary_json (at close)
    /tankside/t_s, trial_time_s     float64 (T,)  s since the first sample / since the trial clock (NaN before)
    /tankside/phase, stage          int8 (T,), attr values = the names of the codes
    /tankside/carefulness, avoidance_score, follow_score, quality   float64 (T,)
    /tankside/robot_target          float32 (T, 2) cm, NaN when the robot holds still
    /tankside/events                compound (t_s float64, type str, text str), one row per event
    /tankside/truth/<name>/positions, orientations   (simulation only) the true poses

Crash safety: rows are kept in memory (a list of tuples, ~0.1 us per step) and written to HDF5 only in
``flush``, which runs at least every ``flush_interval_s`` of wall-clock time (and when the buffer is
large). Between two flushes the library is not touched at all, so the file on disk is always the state of
the last flush: a killed process loses at most the last interval and the file still opens.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from controller.record import PHASE_NAMES, STAGE_NAMES, Event, StepRecord

FORMAT_VERSION = (1, 0)
FORMAT_URL = "https://git.imp.fu-berlin.de/bioroboticslab/robofish/track_format/-/releases/1.0"
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

_NAN = float("nan")
_NAN2 = (_NAN, _NAN)
_EVENT_DTYPE = np.dtype(
    [("t_s", "<f8"), ("type", h5py.string_dtype("utf-8")), ("text", h5py.string_dtype("utf-8"))]
)
# per-step scalar datasets under /tankside: name -> dtype
_SCALARS = {
    "t_s": "<f8",
    "trial_time_s": "<f8",
    "stage": "i1",
    "phase": "i1",
    "carefulness": "<f8",
    "avoidance_score": "<f8",
    "follow_score": "<f8",
    "quality": "<f8",
}
_MAX_BUFFER_ROWS = 4096
_CHUNK_ROWS = 1024


class TrackError(Exception):
    """A track file that cannot be used (missing, truncated, not HDF5, no fish); the message is one line."""


# ------------------------------------------------------------------------------------------------ reading
@dataclass
class Entity:
    name: str
    category: str  # "fish" | "robot" | another tool's category
    positions: np.ndarray  # (T, 2) float cm, NaN where lost
    orientations: np.ndarray  # (T, 2) float (cos, sin), NaN where lost


@dataclass
class Track:
    path: Path
    frequency_hz: float
    entities: dict[str, Entity]
    tankside: dict[str, np.ndarray] | None = None  # per-step arrays of /tankside (None for foreign files)
    value_names: dict[str, list[str]] = field(default_factory=dict)  # e.g. "phase" -> PHASE_NAMES
    truth: dict[str, Entity] | None = None
    events: list[Event] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    summary: dict | None = None  # written at close; None if the writer never closed (crash)
    attrs: dict = field(default_factory=dict)  # root attributes
    notes: list[str] = field(default_factory=list)  # what the reader had to assume

    @property
    def dt_s(self) -> float:
        return 1.0 / self.frequency_hz

    @property
    def n_steps(self) -> int:
        return max((len(e.positions) for e in self.entities.values()), default=0)

    @property
    def fish(self) -> list[Entity]:
        return [e for e in self.entities.values() if e.category == "fish"]

    @property
    def robot(self) -> Entity | None:
        return next((e for e in self.entities.values() if e.category == "robot"), None)

    @property
    def is_ours(self) -> bool:
        return self.tankside is not None


def _attr_value(v):
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray):
        return [_attr_value(x) for x in v.tolist()] if v.dtype.kind in "OSU" else v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _check_signature(p: Path) -> None:
    """HDF5 files start with the signature at offset 0, 512, 1024, ... (user block)."""
    try:
        with p.open("rb") as fh:
            for off in (0, 512, 1024, 2048, 4096):
                fh.seek(off)
                if fh.read(8) == HDF5_SIGNATURE:
                    return
    except OSError as err:
        raise TrackError(f"{p}: cannot read ({err.strerror or err})") from None
    raise TrackError(f"{p}: not an HDF5 track file")


def _open(p: Path) -> h5py.File:
    if not p.exists():
        raise TrackError(f"{p}: no such file")
    if p.is_dir():
        raise TrackError(f"{p}: is a directory, not a track file")
    _check_signature(p)
    try:
        return h5py.File(p, "r")
    except OSError:
        pass
    # a file being written by another process (a running trial) is locked: read its last flushed state
    try:
        return h5py.File(p, "r", locking=False)
    except OSError:
        raise TrackError(f"{p}: truncated or damaged HDF5 file") from None


def _read_pose_group(g: h5py.Group, name: str) -> tuple[np.ndarray, np.ndarray]:
    if "positions" not in g:
        raise TrackError(f"entity {name!r} has no positions dataset")
    pos = np.asarray(g["positions"][()], dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] < 2:
        raise TrackError(f"entity {name!r}: positions must be (T, 2), got {pos.shape}")
    ori = None
    if pos.shape[1] >= 3:  # (x, y, heading_rad) variant
        ori = np.stack([np.cos(pos[:, 2]), np.sin(pos[:, 2])], axis=1)
    pos = pos[:, :2]
    if "orientations" in g:
        o = np.asarray(g["orientations"][()], dtype=np.float64)
        if o.ndim == 1 or (o.ndim == 2 and o.shape[1] == 1):  # heading in rad
            o = o.reshape(-1)
            ori = np.stack([np.cos(o), np.sin(o)], axis=1)
        elif o.ndim == 2 and o.shape[1] >= 2:
            ori = o[:, :2]
    if ori is None:
        ori = np.full_like(pos, np.nan)
    n = min(len(pos), len(ori))
    return pos[:n], ori[:n]


def _category(name: str, g: h5py.Group) -> str:
    c = _attr_value(g.attrs.get("category", ""))
    if c:
        return str(c)
    return "robot" if "robot" in name.lower() else "fish"


def _frequency(f: h5py.File, notes: list[str]) -> float:
    s = f.get("samplings")
    if isinstance(s, h5py.Group):
        default = _attr_value(s.attrs.get("default", ""))
        names = [default] if default in s else []
        names += [n for n in s if n not in names]
        for n in names:
            hz = s[n].attrs.get("frequency_hz")
            if hz is not None and float(hz) > 0:
                return float(hz)
    notes.append("no sampling frequency in the file: 25 Hz assumed")
    return 25.0


def read_track(path: str | Path) -> Track:
    """Load a robofish 1.0 track file (ours with its /tankside group, or a foreign one).

    Raises TrackError with a one-line message for a missing, truncated or non-HDF5 file and for a file
    without a fish entity.
    """
    p = Path(path)
    f = _open(p)
    try:
        return _read(f, p)
    except TrackError as err:
        raise TrackError(f"{p}: {err}") from None
    except (OSError, KeyError, ValueError, TypeError) as err:  # damaged inside
        raise TrackError(f"{p}: damaged track file ({type(err).__name__}: {err})".splitlines()[0]) from None
    finally:
        f.close()


def _read(f: h5py.File, p: Path) -> Track:
    notes: list[str] = []
    attrs = {k: _attr_value(v) for k, v in f.attrs.items()}
    hz = _frequency(f, notes)
    ents = f.get("entities")
    if not isinstance(ents, h5py.Group) or len(ents) == 0:
        raise TrackError("no entities group (not a robofish track file)")
    entities: dict[str, Entity] = {}
    for name in ents:
        g = ents[name]
        if not isinstance(g, h5py.Group):
            continue
        pos, ori = _read_pose_group(g, name)
        entities[name] = Entity(name, _category(name, g), pos, ori)
    if not any(e.category == "fish" for e in entities.values()):
        raise TrackError("no fish entity")
    track = Track(path=p, frequency_hz=hz, entities=entities, attrs=attrs, notes=notes)
    ts = f.get("tankside")
    if isinstance(ts, h5py.Group):
        _read_tankside(ts, track)
    # a writer killed mid-flush could leave datasets of unequal length: keep the common part
    n = min([len(e.positions) for e in entities.values()]
            + [len(v) for v in (track.tankside or {}).values()])
    if n < track.n_steps:
        track.notes.append(f"datasets of unequal length: the first {n} samples kept")
        for e in list(entities.values()) + list((track.truth or {}).values()):
            e.positions, e.orientations = e.positions[:n], e.orientations[:n]
        if track.tankside:
            track.tankside = {k: v[:n] for k, v in track.tankside.items()}
    return track


def _read_tankside(ts: h5py.Group, track: Track) -> None:
    arrays: dict[str, np.ndarray] = {}
    for name, obj in ts.items():
        if isinstance(obj, h5py.Dataset) and name != "events":
            arrays[name] = obj[()]
            if "values" in obj.attrs:
                track.value_names[name] = [str(_attr_value(x)) for x in obj.attrs["values"]]
    track.tankside = arrays
    if "events" in ts:
        ev = ts["events"][()]
        track.events = [Event(float(r["t_s"]), _attr_value(r["type"]), _attr_value(r["text"])) for r in ev]
    pj = ts.attrs.get("parameters_json")
    if pj is not None:
        track.params = json.loads(_attr_value(pj))
    else:
        track.params = {k: _attr_value(v) for k, v in ts.attrs.items() if k not in ("summary_json", "summary")}
    sj = ts.attrs.get("summary_json", ts.attrs.get("summary"))
    if sj is not None:
        track.summary = json.loads(_attr_value(sj))
    if "truth" in ts:
        truth = {}
        for name, g in ts["truth"].items():
            pos, ori = _read_pose_group(g, name)
            cat = track.entities[name].category if name in track.entities else _category(name, g)
            truth[name] = Entity(name, cat, pos, ori)
        track.truth = truth


# ------------------------------------------------------------------------------------------------ writing
_monotonic = time.monotonic


def _put(d: h5py.Dataset, n0: int, n1: int, values: np.ndarray) -> None:
    # The flush runs inside a control step once a second. h5py's low-level calls, the same as Dataset.resize + write_direct without their Python overhead:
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
    pos, ori = _poses(poses)
    _put(pair[0], n0, n1, pos)
    _put(pair[1], n0, n1, ori)


def _poses(poses: list) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) positions and (n, 2) (cos, sin) orientations of Pose-or-None, NaN for None."""
    nan = _NAN
    x = np.array([nan if p is None else p.x_cm for p in poses], dtype=np.float64)
    y = np.array([nan if p is None else p.y_cm for p in poses], dtype=np.float64)
    h = np.array([nan if p is None else p.heading_rad for p in poses], dtype=np.float64)
    return np.stack([x, y], axis=1), np.stack([np.cos(h), np.sin(h)], axis=1)


def _xy(points: list) -> np.ndarray:
    return np.array([_NAN2 if q is None else q for q in points], dtype=np.float64).reshape(-1, 2)


def _columns(recs: list[StepRecord]) -> dict[str, np.ndarray]:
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

def _software_version() -> str:
    try:
        from importlib.metadata import version

        return version("tankside")
    except Exception:  # not installed (running from a bare checkout)
        return "unknown"


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    return v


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
    return json.dumps(_jsonable(v))


class TrackWriter:
    """Write a trial's track file as it runs (see the module docstring for the layout).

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
        if not fish_names:
            raise ValueError("a track needs at least one fish")
        if dt_s <= 0:
            raise ValueError("dt_s must be positive")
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
        self._params = {k: _jsonable(v) for k, v in attrs.items() if k != "world_size_cm"}
        self._params.setdefault("software_version", _software_version())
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
            for key, dt in _SCALARS.items()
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
        self._ev_ds = ts.create_dataset("events", shape=(0,), maxshape=(None,), dtype=_EVENT_DTYPE,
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
        self._params[key] = _jsonable(value)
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
            cols = _columns(recs)
            for key, d in self._scalar_ds.items():
                _put(d, n0, n1, cols[key])
            _put(self._target_ds, n0, n1, _xy([r.target_cm for r in recs]))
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
            ev = np.array(self._events, dtype=_EVENT_DTYPE)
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
            self._ts.attrs["summary_json"] = json.dumps(_jsonable(summary))
        self._f.close()
        self._closed = True

    def __enter__(self) -> "TrackWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""Read any robofish 1.0 track file (ours with its /tankside group, or another tool's) into a Track.

The reader is lenient where the format allows variants ((x, y, heading) positions, headings in rad, no
sampling group, a file still being written by a running trial) and says what it assumed in
``Track.notes``; it refuses with a one-line :class:`TrackError` what it cannot use.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from controller.trial_log import Event
from controller.tracks.format import EVENT_TYPED_FIELDS, HDF5_SIGNATURE, Entity, Track, TrackError, event_of_row
from controller.tracks.legacy import typed_fields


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


def read_open_file(f: h5py.File, path: str | Path) -> Track:
    """The Track of a file open already (a writer's own, to add the steps it still holds in memory)."""
    return _read(f, Path(path))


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


def _event(row, names: tuple[str, ...]) -> Event:
    """One row of /tankside/events; a file from before the typed fields gets them from its text, once."""
    type_, text = _attr_value(row["type"]), _attr_value(row["text"])
    if all(f in names for f in EVENT_TYPED_FIELDS):
        return event_of_row(row["t_s"], type_, text, *(_attr_value(row[f]) for f in EVENT_TYPED_FIELDS))
    return Event(float(row["t_s"]), type_, text, **typed_fields(type_, text))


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
        track.events = [_event(r, ev.dtype.names) for r in ev]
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

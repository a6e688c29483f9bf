"""The robofish track format as Tankside writes it (docs/method.md §10, docs/track-format.md).

Layout (robofish track format 1.0 plus one ``/tankside`` group)::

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
    /tankside/events                compound (t_s float64, type, text, stage, end_reason, prompt_kind str)
    /tankside/truth/<name>/positions, orientations   (simulation only) the true poses

This module holds the format's constants, what a read track is (:class:`Track`, :class:`Entity`) and
how parameters become JSON values; writing.py writes a file as a trial runs, reading.py reads any.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from controller.trial_log import Event

FORMAT_VERSION = (1, 0)
FORMAT_URL = "https://git.imp.fu-berlin.de/bioroboticslab/robofish/track_format/-/releases/1.0"
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

_STR = h5py.string_dtype("utf-8")
# one row per event; the typed fields (controller/trial_log.py: Event) are "" where they do not apply. Files
# written before the typed fields have only (t_s, type, text): reading.py fills them (tracks/legacy.py).
EVENT_DTYPE = np.dtype(
    [("t_s", "<f8"), ("type", _STR), ("text", _STR), ("stage", _STR), ("end_reason", _STR), ("prompt_kind", _STR)]
)
EVENT_TYPED_FIELDS = ("stage", "end_reason", "prompt_kind")


def event_row(ev: Event) -> tuple:
    """An event as a row of EVENT_DTYPE."""
    return (float(ev.t_s), str(ev.type), str(ev.text), ev.stage or "", ev.end_reason or "", ev.prompt_kind or "")


def event_of_row(t_s: float, type_: str, text: str, stage: str, end_reason: str, prompt_kind: str) -> Event:
    """The event of a row of EVENT_DTYPE ("" -> None)."""
    return Event(float(t_s), type_, text, prompt_kind=prompt_kind or None, stage=stage or None,
                 end_reason=end_reason or None)
# per-step scalar datasets under /tankside: name -> dtype
SCALAR_DTYPES = {
    "t_s": "<f8",
    "trial_time_s": "<f8",
    "stage": "i1",
    "phase": "i1",
    "carefulness": "<f8",
    "avoidance_score": "<f8",
    "follow_score": "<f8",
    "quality": "<f8",
}


class TrackError(Exception):
    """A track file that cannot be used (missing, truncated, not HDF5, no fish); the message is one line."""


@dataclass
class Entity:
    name: str
    category: str  # "fish" | "robot" | another tool's category
    positions: np.ndarray  # (T, 2) float cm, NaN where lost
    orientations: np.ndarray  # (T, 2) float (cos, sin), NaN where lost

    @property
    def headings_rad(self) -> np.ndarray:
        """(T,) heading angles (rad, counter-clockwise from +x) of the stored orientations, NaN where lost."""
        return np.arctan2(self.orientations[:, 1], self.orientations[:, 0])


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


@functools.cache
def software_version() -> str:
    """The installed tankside version, stored with every track ("unknown" in a bare checkout); looked
    up once per process (importlib.metadata takes a few ms)."""
    try:
        from importlib.metadata import version

        return version("tankside")
    except Exception:  # not installed (running from a bare checkout)
        return "unknown"


def jsonable(v):
    """A trial parameter as a JSON value (numpy scalars and arrays, paths, enum members, nested lists and dicts)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, str):
        return str(v)  # a StrEnum member (Mode, TrialStatus ...) as its plain value
    return v

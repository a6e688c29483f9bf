"""A trial as the experiment's results take it in (controller/analysis/results.py, counting.py, figures.py):
what the service reads from its database and track files (server/experiment_results.py), what
`tankside report` reads from track files and what `tankside study` simulates all give these records.
"""

# No `from __future__ import annotations`: TypedDict must see NotRequired[...] itself (Python 3.11).
from typing import TYPE_CHECKING, Any, NotRequired, TypedDict

if TYPE_CHECKING:
    from controller.analysis.summary import TrialSummary


class TrialRecord(TypedDict):
    """One finished trial. ``summary``: :func:`controller.analysis.summary.summarise`'s (None when the
    track could not be analysed); ``series``: :func:`controller.analysis.series.trial_series`'s per-trial
    arrays (None where only counting needs the record); ``problem``: why the track could not be used."""

    trial_id: int
    mode: str | None
    status: str  # the trial's status (controller.statuses.TrialStatus)
    summary: "TrialSummary | None"
    problem: str | None
    fish_tag: NotRequired[str]
    body_size_mm: NotRequired[float | None]
    series: NotRequired[dict | None]
    # what the counting rule (counting.py) reads besides status and summary, where the service knows it
    started: NotRequired[bool]  # False: the trial never ran (taken off the queue)
    excluded: NotRequired[bool]
    excluded_reason: NotRequired[str | None]
    session: NotRequired[dict[str, Any]]  # the experimenter's session fields
    experimenter_notes: NotRequired[list[str]]
    track_file: NotRequired[str | None]  # relative to the data folder (the service)
    file: NotRequired[str]  # the track file given (`tankside report`)


class LeftOut(TypedDict):
    """A trial the results leave out, and why (counting.py's rule, the experimenter's reason ...)."""

    trial_id: int
    status: str
    reason: str
    excluded: NotRequired[bool]  # True when the experimenter excluded it

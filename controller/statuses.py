"""A trial's status (docs/api.md "Statuses"), defined here once: the control loop (running, then how it
ended), the analysis (which statuses it may include), the service's tables and the panel (GET /api/meta)
take them from here. Compare and store the members, never bare strings (tests/package/test_vocabulary_enums.py)."""

from __future__ import annotations

from enum import StrEnum


class TrialStatus(StrEnum):
    """A trial's place in the queue and how it ended."""

    QUEUED = "queued"
    RUNNING = "running"
    COMPLETED = "completed"  # the trial duration was reached
    STOPPED = "stopped"  # ended early (the experimenter, or the fish never left the box); data analysed
    ABORTED = "aborted"  # does not count (before it started: the fish is free again)
    INTERRUPTED = "interrupted"  # the service died or was shut down during the trial


TRIAL_STATUSES: tuple[TrialStatus, ...] = tuple(TrialStatus)
# ended, one way or another: a trial's end reloads its experiment's results
FINISHED_STATUSES: tuple[TrialStatus, ...] = tuple(s for s in TrialStatus
                                                   if s not in (TrialStatus.QUEUED, TrialStatus.RUNNING))
# what an experiment's results may analyse (aborted trials never count), and what they analyse by default
INCLUDABLE_STATUSES: tuple[TrialStatus, ...] = (TrialStatus.COMPLETED, TrialStatus.STOPPED, TrialStatus.INTERRUPTED)
DEFAULT_INCLUDED_STATUSES: tuple[TrialStatus, ...] = (TrialStatus.COMPLETED, TrialStatus.STOPPED)

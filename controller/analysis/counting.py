"""What counts: the one rule deciding which of an experiment's trials are analysed and why the others
are left out (docs/analysis.md "What counts"). Pure: trial records in, (analysed, left out) out. The
results, the figures, the CSV, the report and the experiment's ``analysed`` counts all use it.

A trial record (controller/analysis/trial_record.py) may also carry ``excluded`` (bool), ``excluded_reason``
(the experimenter's words) and ``started`` (False: the trial never ran, e.g. taken off the queue).

In order, a trial is
1. not listed at all while it is queued or running, or when it was removed from the queue (aborted
   before it started: it never ran);
2. left out when it was aborted (aborted trials never count);
3. left out when the experimenter excluded it, with the experimenter's reason;
4. left out when its status is not among the statuses analysed (``include``);
5. left out when its track is missing or unreadable, or it has no summary;
6. left out when its trial clock never started (the fish never left the start box, e.g. an emergency
   stop during the acclimatisation): there is no trial proper to measure;
7. analysed otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from controller.analysis.trial_record import LeftOut, TrialRecord
from controller.statuses import TrialStatus

if TYPE_CHECKING:
    from controller.analysis.summary import TrialSummary

NEVER_STARTED = "the trial clock never started (the fish had not left the start box): nothing to analyse"
ABORTED = "aborted trials are never analysed"
NO_SUMMARY = "the trial has no summary (its track was not analysed)"


def removed_from_queue(record: TrialRecord) -> bool:
    """An aborted trial that never started: taken off the queue, it never ran (not a finished trial)."""
    return record["status"] == TrialStatus.ABORTED and record.get("started") is False


def trial_clock_started(summary: TrialSummary) -> bool:
    """Whether the trial proper (stage ``trial``, docs/method.md §2: from the fish leaving the start box)
    has any length; a file without stages is analysed whole (docs/method.md §8) and always has."""
    return (summary.get("duration_s") or 0.0) > 0.0


def left_out_reason(record: TrialRecord, include: Sequence[str]) -> str | None:
    """Why the trial is left out of the results (None: it is analysed). Call only for listed trials."""
    st = record["status"]
    if st == TrialStatus.ABORTED:
        return ABORTED
    if record.get("excluded"):
        why = (record.get("excluded_reason") or "").strip()
        return f"excluded by the experimenter: {why}" if why else "excluded by the experimenter"
    if st not in include:
        return f"the status {st} is not among the statuses analysed ({', '.join(include)})"
    if record.get("problem"):
        return record["problem"]
    summary = record.get("summary")
    if summary is None:
        return NO_SUMMARY
    if not trial_clock_started(summary):
        return NEVER_STARTED
    return None


def listed(record: TrialRecord) -> bool:
    """Whether the trial appears in the results at all (analysed or left out)."""
    return record["status"] not in (TrialStatus.QUEUED, TrialStatus.RUNNING) and not removed_from_queue(record)


def what_counts(records: Sequence[TrialRecord], include: Sequence[str]) -> tuple[list[TrialRecord], list[LeftOut]]:
    """(the records analysed, ``[{trial_id, status, reason}]`` of the records left out), in record order."""
    used, left_out = [], []
    for r in records:
        if not listed(r):
            continue
        reason = left_out_reason(r, include)
        if reason is None:
            used.append(r)
        else:
            entry = LeftOut(trial_id=r["trial_id"], status=r["status"], reason=reason)
            if r.get("excluded"):
                entry["excluded"] = True
            left_out.append(entry)
    return used, left_out


def analysed_counts(records: Sequence[TrialRecord], modes: Sequence[str], include: Sequence[str]) -> dict[str, int]:
    """Trials analysed per mode: the results' ``N`` (the experiment's ``analysed``)."""
    used, _ = what_counts(records, include)
    return {m: sum(1 for r in used if r["mode"] == m) for m in modes}

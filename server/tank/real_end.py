"""A trial's real end, wherever it is written: the status the service stored (e.g. "interrupted" after a
crash, though the worker closed the track with "stage ended (aborted)") in the summary's ``status``, in
the stage events of the database and in the track file's event log (docs/service.md "Faults")."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

from sqlmodel import Session, select

from controller.trial_log import Event as LogEvent
from server.models import TrialEvent

log = logging.getLogger("tankside.tank")

ENDED = "ended ("


def ended_status(text: str) -> str | None:
    """The status of a stage event "ended (STATUS): reason" (None for any other text)."""
    if not text.startswith(ENDED) or ")" not in text:
        return None
    return text[len(ENDED):].split(")", 1)[0]


def end_text(text: str, status: str) -> str:
    """The stage event's text with the real status: "ended (aborted): x" -> "ended (interrupted): x"."""
    old = ended_status(text)
    return text if old is None or old == status else f"{ENDED}{status}){text[len(ENDED) + len(old) + 1:]}"


def is_end(ev) -> bool:
    """The event that ends the trial: a stage event with a typed ``end_reason`` (controller/trial_log.py:
    Event; nothing is parsed out of the text)."""
    return ev.type == "stage" and ev.end_reason is not None


def with_real_end(status: str, summary: dict | None, events: list[LogEvent]) -> tuple[dict | None, list[LogEvent]]:
    """(summary, events) of the track, saying the trial's real end ``status`` (the ending events' typed
    ``end_reason`` and their text)."""
    if summary is not None and summary.get("status") not in (None, status):
        summary = {**summary, "status": status}
    return summary, [replace(e, text=end_text(e.text, status), end_reason=str(status)) if is_end(e) else e
                     for e in events]


def store_real_end(s: Session, trial_id: int, status: str, reason: str, track_path: Path | None) -> None:
    """Make the database's ending events and the track file say ``status``: events stored as the worker
    sent them are rewritten (``end_reason`` and text); the track file gets one more ending event (the
    last one wins: controller/analysis/summary.py reads the last typed ``end_reason``)."""
    for ev in s.exec(select(TrialEvent).where(TrialEvent.trial_id == trial_id, TrialEvent.type == "stage")):
        if is_end(ev) and (ev.end_reason != status or end_text(ev.text, status) != ev.text):
            ev.end_reason = str(status)
            ev.text = end_text(ev.text, status)
            s.add(ev)
    if track_path is None or not track_path.is_file():
        return
    try:
        from controller.tracks import read_track
        from controller.tracks.writing import append_events

        track = read_track(track_path)
        ends = [e for e in track.events if is_end(e)]
        if ends and ends[-1].end_reason != status:
            append_events(track_path, [LogEvent(ends[-1].t_s, "stage", f"{ENDED}{status}): {reason}",
                                                stage="ended", end_reason=str(status))])
    except Exception as err:  # noqa: BLE001 - a track that cannot take the note is still the record
        log.warning("could not record the real end of trial %d in its track: %s", trial_id, err)

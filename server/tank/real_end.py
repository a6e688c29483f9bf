"""A trial's real end, wherever it is written: the status the service stored (e.g. "interrupted" after a
crash, though the worker closed the track with "stage ended (aborted)") in the summary's ``status``, in
the stage events of the database and in the track file's event log (docs/service.md "Faults")."""

from __future__ import annotations

import logging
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


def with_real_end(status: str, summary: dict | None, events: list[LogEvent]) -> tuple[dict | None, list[LogEvent]]:
    """(summary, events) of the track, saying the trial's real end ``status``."""
    if summary is not None and summary.get("status") not in (None, status):
        summary = {**summary, "status": status}
    return summary, [LogEvent(e.t_s, e.type, end_text(e.text, status)) if e.type == "stage" else e for e in events]


def store_real_end(s: Session, trial_id: int, status: str, reason: str, track_path: Path | None) -> None:
    """Make the database's stage events and the track file say ``status``: events stored as the worker
    sent them are rewritten; the track file gets one more stage event (its last "ended (...)" wins)."""
    last = None
    for ev in s.exec(select(TrialEvent).where(TrialEvent.trial_id == trial_id, TrialEvent.type == "stage")):
        if ended_status(ev.text) is not None:
            last = ev if last is None or (ev.t_s or 0.0) >= (last.t_s or 0.0) else last
            fixed = end_text(ev.text, status)
            if fixed != ev.text:
                ev.text = fixed
                s.add(ev)
    if track_path is None or not track_path.is_file():
        return
    try:
        from controller.tracks import read_track
        from controller.tracks.writing import append_events

        track = read_track(track_path)
        ends = [e for e in track.events if e.type == "stage" and ended_status(e.text) is not None]
        if ends and ended_status(ends[-1].text) != status:
            append_events(track_path, [LogEvent(ends[-1].t_s, "stage", f"{ENDED}{status}): {reason}")])
    except Exception as err:  # noqa: BLE001 - a track that cannot take the note is still the record
        log.warning("could not record the real end of trial %d in its track: %s", trial_id, err)

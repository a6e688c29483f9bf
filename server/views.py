"""Rows -> API objects (the Public schemas), with the few queries they need."""

from __future__ import annotations

from pathlib import Path

from sqlmodel import Session, col, func, select

from controller.experimenter import PROMPTS
from controller.modes import Mode
from controller.statuses import TrialStatus
from server.models import (
    BodySize,
    Experiment,
    ExperimentPublic,
    Fish,
    FishPublic,
    PromptPublic,
    Trial,
    TrialEvent,
    TrialPublic,
)
from server.scheduling import holds_fish, next_mode, queue_order
from server.session_values import session_field_types


def fish_public(session: Session, fish: Fish) -> FishPublic:
    return fishes_public(session, [fish])[0]


def fishes_public(session: Session, fishes: list[Fish]) -> list[FishPublic]:
    """Fish with the trial that holds each (if any) and the latest body size: three queries in all."""
    if not fishes:
        return []
    ids = [f.id for f in fishes]
    held = {t.fish_id: t for t in session.exec(select(Trial).where(col(Trial.fish_id).in_(ids), holds_fish()))}
    sizes: dict[int, tuple] = {}
    for fid, mm, at in session.exec(
        select(BodySize.fish_id, BodySize.standard_length_mm, BodySize.measured_at)
        .where(col(BodySize.fish_id).in_(ids))
        .order_by(col(BodySize.measured_at), col(BodySize.id))
    ):
        sizes[fid] = (mm, at)  # ascending: the last one wins
    out = []
    for f in fishes:
        t = held.get(f.id)
        out.append(FishPublic.model_validate(f, update={
            "trial_id": t.id if t else None,
            "trial_status": t.status if t else None,
            "standard_length_mm": sizes.get(f.id, (None, None))[0],
            "standard_length_measured_at": sizes.get(f.id, (None, None))[1],
        }))
    return out


def experiment_public(session: Session, exp: Experiment) -> ExperimentPublic:
    modes = [Mode.COMPETENT] if exp.control_mode is None else [Mode.COMPETENT, exp.control_mode]  # a pre-trial: competent only
    counts: dict[str, dict[str, int]] = {m: {} for m in modes}
    rows = session.exec(
        select(Trial.mode, Trial.status, func.count()).where(Trial.experiment_id == exp.id)
        .group_by(Trial.mode, Trial.status)
    ).all()
    for mode, status, n in rows:
        counts.setdefault(mode, {})[status] = n
    return ExperimentPublic.model_validate(
        exp, update={"modes": modes, "counts": counts, "next_mode": next_mode(session, exp),
                     "session_fields": session_fields(exp), "session_field_types": session_field_types(exp),
                     "analysed": analysed(session, exp)}
    )


def session_fields(exp: Experiment | None) -> list[str]:
    """The names of the session fields the experiment's trials record."""
    return [f["name"] for f in session_field_types(exp)]


def analysed(session: Session, exp: Experiment) -> dict[str, int]:
    """Trials analysed per mode, by the results' rule (controller/analysis/counting.py) with the default
    statuses: the results' N. From the database and the track files' presence (a track that exists but
    cannot be read shows in the results' left_out only)."""
    from server.experiment_results import count_records, modes_of
    from controller.analysis.counting import analysed_counts
    from controller.analysis.results import DEFAULT_INCLUDE

    return analysed_counts(count_records(session, exp), modes_of(exp), DEFAULT_INCLUDE)


def prompts_from_events(events: list[TrialEvent]) -> list[PromptPublic]:
    """The trial's prompts and whether each was acknowledged, from the events' ``prompt_kind``; the
    words come from controller.experimenter.PROMPTS."""
    out: list[PromptPublic] = []
    acked: set[str] = {e.prompt_kind for e in events if e.type == "ack" and e.prompt_kind}
    for e in events:
        if e.type == "prompt" and e.prompt_kind in PROMPTS:
            k = e.prompt_kind
            out.append(PromptPublic(kind=k, text=PROMPTS[k], due_at_s=e.t_s, acknowledged=k in acked))
    return out


def _queue_positions(session: Session) -> dict[int, int]:
    ids = session.exec(select(Trial.id).where(Trial.status == TrialStatus.QUEUED).order_by(*queue_order())).all()
    return {tid: i + 1 for i, tid in enumerate(ids)}


def trials_public(session: Session, trials: list[Trial], data_dir: Path) -> list[TrialPublic]:
    if not trials:
        return []
    ids = [t.id for t in trials]
    positions = _queue_positions(session)
    tags = dict(session.exec(select(Fish.id, Fish.tag).where(col(Fish.id).in_({t.fish_id for t in trials}))).all())
    names = dict(session.exec(select(Experiment.id, Experiment.name)
                              .where(col(Experiment.id).in_({t.experiment_id for t in trials}))).all())
    events: dict[int, list[TrialEvent]] = {i: [] for i in ids}
    for e in session.exec(
        select(TrialEvent).where(col(TrialEvent.trial_id).in_(ids)).order_by(col(TrialEvent.id))
    ):
        events[e.trial_id].append(e)
    out = []
    for t in trials:
        evs = events[t.id]
        out.append(
            TrialPublic(
                id=t.id,
                experiment_id=t.experiment_id,
                fish_id=t.fish_id,
                fish_tag=tags.get(t.fish_id, ""),
                mode=t.mode,
                status=t.status,
                queue_position=positions.get(t.id),
                seed=t.seed,
                tank=t.tank,
                queued_tank=t.queued_tank,
                created_at=t.created_at,
                started_at=t.started_at,
                ended_at=t.ended_at,
                end_reason=t.end_reason,
                track_available=track_available(t, data_dir),
                video_available=video_available(t, data_dir),
                prompts=prompts_from_events(evs),
                events=[e.public() for e in evs],
                summary=t.summary,
                fixed_value=t.fixed_value,
                reference_distribution=t.reference_distribution,
                experiment_name=names.get(t.experiment_id, ""),
                session=t.session or {},
                run_parameters=t.run_parameters,
                excluded=bool(t.excluded),
                excluded_reason=t.excluded_reason,
            )
        )
    return out


def trial_public(session: Session, trial: Trial, data_dir: Path) -> TrialPublic:
    return trials_public(session, [trial], data_dir)[0]


def video_available(trial: Trial, data_dir: Path) -> bool:
    """The trial has ended and its video is beside its track (docs/video.md)."""
    from controller.video.files import VideoFiles

    return (trial.track_file is not None and trial.status != TrialStatus.RUNNING
            and VideoFiles(data_dir / trial.track_file).exists())


def track_available(trial: Trial, data_dir: Path) -> bool:
    return trial.track_file is not None and trial.status != TrialStatus.RUNNING and (data_dir / trial.track_file).is_file()

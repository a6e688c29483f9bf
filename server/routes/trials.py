"""/api/trials: the queue, starting and ending trials, acknowledgements and notes, tracks and traces."""

from __future__ import annotations

from fastapi import APIRouter, Query, Request
from pydantic import BaseModel, ConfigDict, Field
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse
from sqlalchemy import and_, not_, or_
from sqlmodel import col, select

from controller.messages import EventMessage, RecordChange
from controller.statuses import TrialStatus
from server.ids import MAX_ID, TrialId
from server.deps import AuthDep, SessionDep, TankDep
from server.errors import Conflict, NotFound
from server.models import (
    ACK_KINDS,
    Experiment,
    Trial,
    TrialEvent,
    TrialEventCreate,
    TrialMove,
    TrialPublic,
    TrialStatusName,
    TrialUpdate,
)
from server.scheduling import realign_queued_modes
from server.tank.track_reading import trace_from_track
from server.scheduling import queue_order
from server.views import trial_public, trials_public

router = APIRouter(prefix="/api/trials", tags=["trials"], dependencies=[AuthDep])

def get_trial_or_404(session, trial_id: int) -> Trial:
    trial = session.get(Trial, trial_id)
    if trial is None:
        raise NotFound(f"trial {trial_id} not found")
    return trial


def _public(request: Request, session, trial_id: int) -> TrialPublic:
    session.expire_all()
    return trial_public(session, get_trial_or_404(session, trial_id), request.app.state.settings.data_dir)


@router.get("", response_model=list[TrialPublic])
async def list_trials(
    request: Request,
    session: SessionDep,
    status: TrialStatusName | None = Query(None),
    experiment_id: int | None = Query(None, ge=1, le=MAX_ID),
    tank: str | None = Query(None, min_length=1, max_length=64,
                             description="a tank's trials: queued to it or to any tank, or run on it"),
):
    """All trials in queue order (the order they were queued), optionally filtered. A tank's queue is
    ``?status=queued&tank=NAME``: the trials queued to it and those queued to any tank."""
    q = select(Trial)
    if status is not None:
        q = q.where(Trial.status == status)
    if experiment_id is not None:
        q = q.where(Trial.experiment_id == experiment_id)
    if tank is not None:
        q = q.where(of_tank(tank))
    # the queued ones in the order they will run (moved ones by their rank), the others as queued
    rows = list(session.exec(q.order_by(*queue_order()) if status == TrialStatus.QUEUED else q.order_by(col(Trial.id))))
    return trials_public(session, rows, request.app.state.settings.data_dir)


@router.get("/{trial_id}", response_model=TrialPublic)
async def get_trial(trial_id: TrialId, request: Request, session: SessionDep):
    return _public(request, session, trial_id)


def of_tank(name: str):
    """SQL condition on Trial: the trial is in ``name``'s list: queued to it or to any tank (queued ones),
    run on it (the others)."""
    queued = Trial.status == TrialStatus.QUEUED
    return or_(and_(queued, or_(col(Trial.queued_tank).is_(None), Trial.queued_tank == name)),
               and_(not_(queued), Trial.tank == name))


class TrialStartBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    tank: str | None = Field(None, description="the tank to run it on (GET /api/tanks); default: the tank it "
                             "is queued to, else the default tank")


def start_tank(request: Request, trial: Trial, named: str | None, tank):
    """The tank a start runs the trial on: the one named, else the one it is queued to, else the default
    tank. Naming another tank than the one it is queued to is a 409 with the reason."""
    tanks = request.app.state.tanks
    queued = trial.queued_tank if trial.status == TrialStatus.QUEUED else None
    if named and queued and named != queued:
        raise Conflict(f"trial {trial.id} is queued to tank {queued}, not {named}: start it on tank {queued} "
                       "(or name no tank), or queue the fish to tank " + named)
    if named:
        return tanks.get(named)
    if queued:
        if queued not in tanks.services:
            raise Conflict(f"trial {trial.id} is queued to tank {queued}, which this service does not run "
                           f"(its tanks: {', '.join(sorted(tanks.services))}); start it from the service of that tank")
        return tanks.get(queued)
    if tank.active is not None and tank.active.trial_id == trial.id:
        return tank  # (running already: its tank says so)
    return tanks.default


@router.post("/{trial_id}/start", response_model=TrialPublic)
def start_trial(trial_id: TrialId, request: Request, session: SessionDep, tank: TankDep,
                body: TrialStartBody | None = None):
    """Start a queued trial on a tank (``{"tank": NAME}``; default: the tank it is queued to, else the
    default tank). 409 while that tank runs another trial, if this one is not queued, or if it is queued
    to another tank than the one named."""
    tank = start_tank(request, get_trial_or_404(session, trial_id), body.tank if body is not None else None, tank)
    tank.start(trial_id)
    _record_run_parameters(request, session, trial_id, tank)
    return _public(request, session, trial_id)


def _record_run_parameters(request: Request, session, trial_id: int, tank) -> None:
    """What the trial runs with, shown on its page: tank, simulation speed, software version and the
    controller configuration (the service's, with the experiment's duration and the trial's values)."""
    from controller import __version__
    from server.experiment_results import with_trial_values
    from server.tank.start import trial_config

    session.expire_all()
    trial = get_trial_or_404(session, trial_id)
    exp = session.get(Experiment, trial.experiment_id)
    cfg = with_trial_values(trial_config(tank.cfg, exp), trial)
    trial.run_parameters = {"tank": trial.tank,
                            "tank_kind": getattr(tank, "kind", request.app.state.settings.tank), "sim_speed": getattr(tank, "speed", None),
                            "software_version": __version__, "config": cfg.model_dump(mode="json")}
    session.add(trial)
    session.commit()


@router.patch("/{trial_id}", response_model=TrialPublic)
def update_trial(trial_id: TrialId, body: TrialUpdate, request: Request, session: SessionDep):
    """Record session fields (experimenter, water temperature ...), before, during or after the trial:
    the given keys are set; a null or empty value removes one; a number field's value must be a number
    ("26,5" is 26.5). ``{"excluded": true, "excluded_reason": "..."}`` leaves a finished trial out of the
    results (``{"excluded": false}`` takes it in again); the audit log records who and when."""
    from server.session_values import session_field_types
    from server.session_values import session_value

    trial = get_trial_or_404(session, trial_id)
    if body.session is not None:
        kinds = {f["name"]: f for f in session_field_types(session.get(Experiment, trial.experiment_id))}
        values = dict(trial.session or {})
        for key, value in body.session.items():
            key = key.strip()
            if value is None or not str(value).strip():
                values.pop(key, None)
            else:
                values[key] = session_value(key, kinds.get(key), value)
        trial.session = values
    if body.excluded is not None:
        if body.excluded and trial.status in (TrialStatus.QUEUED, TrialStatus.RUNNING):
            raise Conflict(f"trial {trial_id} is {trial.status}; a trial can be excluded once it has ended "
                           "(take a queued one off the queue instead)")
        trial.excluded = body.excluded
        trial.excluded_reason = body.excluded_reason.strip() if body.excluded else None
    session.add(trial)
    session.commit()
    if body.excluded is not None:
        _publish_trial(request, trial_id)
    pub = _public(request, session, trial_id)
    if body.session is not None:  # every open page of the trial shows the values recorded (``session``)
        publish_record(request, "session", pub.model_dump(mode="json"))
    return pub


def _publish_trial(request: Request, trial_id: int) -> None:
    """Every open page (and the results cache) hears that the trial changed (a ``trial`` message)."""
    from sqlmodel import Session

    tanks = getattr(request.app.state, "tanks", None)
    tank = tanks.for_trial(trial_id) if tanks is not None else request.app.state.tank
    with Session(request.app.state.engine) as s:
        trial = s.get(Trial, trial_id)
        if trial is not None:
            tank.publish_trial(s, trial)


def publish_record(request: Request, change: str, trial: dict, trial_ids: list[int] | None = None) -> None:
    """A ``record`` message (controller.messages.RecordChange) to every open page of every tank, e.g. a queue
    edit (``queue``) or session fields recorded (``session``); ``trial`` is a TrialPublic as JSON."""
    tank = request.app.state.tank  # any tank's hub: the lab's clients are shared (server/tank/registry.py)
    tank.to_loop(tank.hub.publish_lab, RecordChange.of(change, trial, trial_ids=trial_ids).to_json())


@router.post("/{trial_id}/move", response_model=list[TrialPublic])
def move_trial(trial_id: TrialId, body: TrialMove, request: Request, session: SessionDep):
    """Move a queued trial to ``position`` in the queue (1: it runs next); answers the queue in its new
    order. The queued trials keep their set of ranks, so trials queued later still come last."""
    trial = get_trial_or_404(session, trial_id)
    if trial.status != TrialStatus.QUEUED:
        raise Conflict(f"trial {trial_id} is {trial.status}; only a queued trial can be moved in the queue")
    queued = list(session.exec(select(Trial).where(Trial.status == TrialStatus.QUEUED).order_by(*queue_order())))
    keys = sorted(t.queue_rank if t.queue_rank is not None else t.id for t in queued)
    order = [t for t in queued if t.id != trial_id]
    order.insert(min(body.position, len(queued)) - 1, trial)
    for key, t in zip(keys, order):
        t.queue_rank = key
        session.add(t)
    session.flush()
    realigned = [t.id for t in realign_queued_modes(session, trial.experiment_id)]  # the modes follow the new order
    session.commit()
    rows = list(session.exec(select(Trial).where(Trial.status == TrialStatus.QUEUED).order_by(*queue_order())))
    public = trials_public(session, rows, request.app.state.settings.data_dir)
    moved = next(p for p in public if p.id == trial_id)
    publish_record(request, "queue", moved.model_dump(mode="json"), realigned)
    return public


@router.post("/{trial_id}/stop", response_model=TrialPublic)
def stop_trial(trial_id: TrialId, request: Request, session: SessionDep, tank: TankDep):
    """End the running trial early; its data are kept and analysed (status stopped)."""
    tank.stop(trial_id)
    return _public(request, session, trial_id)


@router.post("/{trial_id}/abort", response_model=TrialPublic)
def abort_trial(trial_id: TrialId, request: Request, session: SessionDep, tank: TankDep):
    """Abort a running trial (track kept, trial does not count) or take a queued one off the queue."""
    tank.stop(trial_id, abort=True)
    return _public(request, session, trial_id)


@router.post("/{trial_id}/events", response_model=TrialPublic, status_code=201)
def add_event(trial_id: TrialId, body: TrialEventCreate, request: Request, session: SessionDep, tank: TankDep):
    """An acknowledgement (door_opened, lid_removed, box_removed) of a pending prompt of the running
    trial, or a note (any trial). The acknowledgement is recorded by the controller at its next step."""
    get_trial_or_404(session, trial_id)
    note = None
    if body.type in ACK_KINDS:
        tank.acknowledge(trial_id, body.type)
        if body.text:
            note = f"{body.type}: {body.text}"
    else:
        note = body.text or ""
    if note is not None:
        t_s = tank.note_time_s(trial_id)
        session.add(TrialEvent(trial_id=trial_id, t_s=t_s, type="note", text=note, source="api"))
        session.commit()
        pub = _public(request, session, trial_id)
        _publish_note(request, pub.model_dump(mode="json"), t_s, note)
        return pub
    return _public(request, session, trial_id)


def _publish_note(request: Request, trial: dict, t_s: float | None, text: str) -> None:
    """Every open page sees a note the moment it is stored: the pages of the trial's tank as an ``event``
    message (as the controller's), every page of every tank as a ``record`` message (server/live.py)."""
    tanks = getattr(request.app.state, "tanks", None)  # the hub of the trial's tank (server/tank/registry.py)
    tank = tanks.for_trial(trial["id"]) if tanks is not None else request.app.state.tank
    hub, loop = tank.hub, tank.loop
    try:
        loop.call_soon_threadsafe(hub.publish_note, trial, EventMessage(t_s, "note", text))
    except RuntimeError:  # the loop has closed (the service is shutting down)
        pass


@router.get("/{trial_id}/track", response_class=FileResponse,
            responses={200: {"content": {"application/x-hdf5": {}}, "description": "the track file"}})
async def download_track(trial_id: TrialId, request: Request, session: SessionDep):
    """The trial's track file (robofish HDF5). 409 while the trial runs, 404 if there is none."""
    trial = get_trial_or_404(session, trial_id)
    if trial.status == TrialStatus.RUNNING:
        raise Conflict(f"trial {trial_id} is running; its track can be downloaded when it has ended")
    if trial.track_file is None:
        raise NotFound(f"trial {trial_id} has no track (status {trial.status})")
    path = request.app.state.settings.data_dir / trial.track_file
    if not path.is_file():
        raise NotFound(f"the track file of trial {trial_id} is missing from the data folder")
    return FileResponse(path, media_type="application/x-hdf5", filename=path.name)


@router.get("/{trial_id}/trace")
async def trial_trace(trial_id: TrialId, request: Request, tank: TankDep):
    """The recorded traces (t_s, phase, carefulness, scores, fish_xy, robot_xy) at <= 5 Hz."""
    live = tank.trace(trial_id)
    if live is not None:
        return {"trial_id": trial_id, "running": True, **live}

    def from_track():
        from sqlmodel import Session

        from controller.tracks import TrackError

        with Session(request.app.state.engine) as s:
            trial = get_trial_or_404(s, trial_id)
            if trial.track_file is None:
                raise NotFound(f"trial {trial_id} has no track yet (status {trial.status})")
            path = request.app.state.settings.data_dir / trial.track_file
        try:
            return {"trial_id": trial_id, "running": False, **trace_from_track(path)}
        except (TrackError, OSError) as err:
            raise Conflict(f"the track of trial {trial_id} cannot be read: {err}") from None

    return await run_in_threadpool(from_track)

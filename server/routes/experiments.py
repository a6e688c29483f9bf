"""/api/experiments: set up experiments and queue their trials (mode alternation: server/scheduling.py)."""

from __future__ import annotations

import random
import time

from fastapi import APIRouter, HTTPException, Request, Response
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlmodel import col, func, select

from server.ids import ExperimentId
from server.deps import AuthDep, SessionDep, commit_or_409
from server.errors import Conflict, NotFound
from server.models import (
    Experiment,
    ExperimentCreate,
    ExperimentPublic,
    ExperimentUpdate,
    Trial,
    TrialBatch,
    TrialPublic,
    TrialQueue,
)
from server.routes import results
from server.routes.trials import publish_record
from server.scheduling import FishTaken, pick_fish, queue_trials
from server.tank.trial_process import start_fork_server_in_background
from server.views import experiment_public, trials_public

QUEUE_ATTEMPTS = 10

router = APIRouter(prefix="/api/experiments", tags=["experiments"], dependencies=[AuthDep])


def get_experiment_or_404(session, experiment_id: int) -> Experiment:
    exp = session.get(Experiment, experiment_id)
    if exp is None:
        raise NotFound(f"experiment {experiment_id} not found")
    return exp


def _name_taken(session, name: str, other_than: int | None = None) -> None:
    found = session.exec(select(Experiment).where(Experiment.name == name)).first()
    if found is not None and found.id != other_than:
        raise Conflict(f"an experiment named {name!r} exists already (experiment {found.id})")


@router.post("", response_model=ExperimentPublic, status_code=201)
def create_experiment(body: ExperimentCreate, request: Request, session: SessionDep):
    _name_taken(session, body.name)
    if body.reference_experiment_id is not None:  # a pre-trial with at least one finished trial
        results.check_reference(request, session, body.reference_experiment_id)
    exp = Experiment.model_validate(body)
    session.add(exp)
    commit_or_409(session, f"an experiment named {body.name!r} exists already")
    session.refresh(exp)
    return experiment_public(session, exp)


@router.get("", response_model=list[ExperimentPublic])
async def list_experiments(session: SessionDep):
    return [experiment_public(session, e) for e in session.exec(select(Experiment).order_by(col(Experiment.id)))]


@router.get("/{experiment_id}", response_model=ExperimentPublic)
async def get_experiment(experiment_id: ExperimentId, session: SessionDep):
    return experiment_public(session, get_experiment_or_404(session, experiment_id))


@router.patch("/{experiment_id}", response_model=ExperimentPublic)
def update_experiment(experiment_id: ExperimentId, body: ExperimentUpdate, session: SessionDep):
    exp = get_experiment_or_404(session, experiment_id)
    data = body.model_dump(exclude_unset=True)
    if "name" in data:
        if data["name"] is None:
            raise HTTPException(422, "name: an experiment needs a name")
        _name_taken(session, data["name"], other_than=exp.id)
    exp.sqlmodel_update(data)
    session.add(exp)
    session.commit()
    session.refresh(exp)
    return experiment_public(session, exp)


@router.delete("/{experiment_id}", status_code=204)
def delete_experiment(experiment_id: ExperimentId, session: SessionDep):
    """Delete an experiment that has no trial (one set up by mistake); refused (409) once it has one."""
    exp = get_experiment_or_404(session, experiment_id)
    n = session.exec(select(func.count()).select_from(Trial).where(Trial.experiment_id == exp.id)).one()
    if n:
        raise Conflict(f"experiment {exp.id} ({exp.name}) has {n} trial{'s' if n != 1 else ''}; an experiment "
                       "with trials is kept (rename it instead)")
    used = session.exec(select(Experiment).where(Experiment.reference_experiment_id == exp.id)).first()
    if used is not None:
        raise Conflict(f"experiment {exp.id} ({exp.name}) is the reference of experiment {used.id} ({used.name})")
    session.delete(exp)
    session.commit()
    return Response(status_code=204)


def _queue_tank(session, name: str | None) -> str | None:
    """The tank a trial is queued to: a tank record (of this service or of another on the same database)."""
    from server.tank.models import TankRow

    if name is None:
        return None
    if session.get(TankRow, name) is None:
        names = session.exec(select(TankRow.name).order_by(TankRow.name)).all()
        raise NotFound(f"tank {name!r} not found (tanks: {', '.join(names)}); queue to one of them or leave tank out")
    return name


def _queue(request: Request, session, exp: Experiment, fish_ids: list[int] | None, count: int | None,
           tank: str | None = None):
    if exp.archived:
        raise Conflict(f"experiment {exp.id} ({exp.name}) is archived; take it out of the archive to queue trials")
    tank = _queue_tank(session, tank)
    # "The next fish due": another request may queue the same fish at the same moment (the unique index
    # refuses the second); then pick again, so that both get a fish while fish are due.
    for attempt in range(QUEUE_ATTEMPTS):
        try:
            fish = pick_fish(session, fish_ids, count)  # NotFound / Conflict: the session is rolled back (deps)
            trials = queue_trials(session, exp, fish, tank)
            results.record_values(request, session, exp, trials)  # the fixed value and reference distribution used
            session.commit()
            break
        except (IntegrityError, OperationalError, FishTaken) as err:
            session.rollback()
            if fish_ids is not None and isinstance(err, FishTaken):
                raise  # a named fish that has a trial: the message names it
            if fish_ids is not None and isinstance(err, IntegrityError):
                raise Conflict("a fish was queued by another request at the same time; try again") from None
            if attempt == QUEUE_ATTEMPTS - 1 or (isinstance(err, OperationalError) and attempt >= 2):
                raise  # (a database locked by another program: 503 after a few tries)
            time.sleep(random.uniform(0.005, 0.03) * (attempt + 1))
    for t in trials:
        session.refresh(t)
    start_fork_server_in_background()  # the trial's worker forks from it (server/tank/trial_process.py)
    public = trials_public(session, trials, request.app.state.settings.data_dir)
    if public:  # every open page hears of the queue edit (a ``record`` message, change ``queue``)
        publish_record(request, "queue", public[0].model_dump(mode="json"), [p.id for p in public])
    return public


@router.post("/{experiment_id}/trials", response_model=TrialPublic, status_code=201)
def queue_trial(experiment_id: ExperimentId, request: Request, session: SessionDep, body: TrialQueue | None = None):
    """Queue one trial: for ``fish_id``, or without it for the next fish due."""
    exp = get_experiment_or_404(session, experiment_id)
    fish_id = body.fish_id if body else None
    return _queue(request, session, exp, [fish_id] if fish_id is not None else None, None if fish_id else 1,
                  body.tank if body else None)[0]


@router.post("/{experiment_id}/trials/batch", response_model=list[TrialPublic], status_code=201)
def queue_batch(experiment_id: ExperimentId, body: TrialBatch, request: Request, session: SessionDep):
    """Queue several trials in one transaction: ``count`` fish due, or the listed ``fish_ids``, to
    ``tank``'s queue (left out: any tank)."""
    exp = get_experiment_or_404(session, experiment_id)
    return _queue(request, session, exp, body.fish_ids, body.count, body.tank)


@router.get("/{experiment_id}/trials", response_model=list[TrialPublic])
async def list_experiment_trials(experiment_id: ExperimentId, request: Request, session: SessionDep):
    exp = get_experiment_or_404(session, experiment_id)
    rows = list(session.exec(select(Trial).where(Trial.experiment_id == exp.id).order_by(col(Trial.id))))
    return trials_public(session, rows, request.app.state.settings.data_dir)

"""Which fish is due and which mode the next trial gets (docs/method.md §2).

- A fish is *held* by a trial that is queued, running or finished; an aborted trial (before or after it
  started) frees its fish again: it does not count. A held fish is never queued again, in any experiment.
- Due fish: registered and not held, oldest arrival first (fish without an arrival date last, then in
  order of registration).
- The next trial of an experiment gets the mode (competent or the control mode) with fewer trials that
  are queued, running or finished, aborted ones not counting; on a tie the opposite of the mode of the
  trial before it, or ``first_mode`` for the very first. "Before" is: the trials that ran or run (by id),
  then the queued ones in queue order. The queued trials' modes are given again by the same rule after
  every removal, move or abort (:func:`realign_queued_modes`), so the queue always alternates.
"""

from __future__ import annotations

import secrets

from sqlalchemy import and_, exists, func, not_
from sqlmodel import Session, col, select

from controller.modes import Mode
from controller.statuses import TrialStatus
from server.errors import Conflict, NotFound
from server.models import Experiment, Fish, Trial


def holds_fish():
    """SQL condition on Trial: the trial holds its fish (the same as the unique index's condition): every
    trial but an aborted one (an aborted trial does not count, so its fish can be queued again)."""
    return Trial.status != TrialStatus.ABORTED


def counts_for_alternation():
    """SQL condition on Trial: the trial counts for the mode balance (everything but aborted)."""
    return Trial.status != TrialStatus.ABORTED


def due_fish(session: Session, limit: int | None = None) -> list[Fish]:
    held = exists().where(and_(Trial.fish_id == Fish.id, holds_fish()))
    q = (
        select(Fish)
        .where(not_(held))
        .order_by(col(Fish.arrived_on).is_(None), col(Fish.arrived_on), col(Fish.id))
    )
    if limit is not None:
        q = q.limit(limit)
    return list(session.exec(q))


def holding_trial(session: Session, fish_id: int) -> Trial | None:
    return session.exec(select(Trial).where(Trial.fish_id == fish_id, holds_fish())).first()


def choose_mode(counts: dict[str, int], last_mode: str | None, first_mode: str, control_mode: str | None) -> str:
    """Pure rule: fewer trials wins; tie -> opposite of the last, or first_mode when there is none.
    A pre-trial experiment (no control mode) runs the competent mode only."""
    if control_mode is None:
        return Mode.COMPETENT
    a, b = counts.get(Mode.COMPETENT, 0), counts.get(control_mode, 0)
    if a != b:
        return Mode.COMPETENT if a < b else control_mode
    if last_mode is None:
        return first_mode
    return control_mode if last_mode == Mode.COMPETENT else Mode.COMPETENT


def next_mode(session: Session, experiment: Experiment) -> str:
    """The mode the next queued trial gets: the alternation over the trials that ran or run, then the
    queued ones in queue order (:func:`alternated_modes`)."""
    ran, waiting = _ran_and_waiting(session, experiment)
    return alternated_modes(ran, len(waiting) + 1, experiment.first_mode, experiment.control_mode)[-1]


def _ran_and_waiting(session: Session, experiment: Experiment) -> tuple[list[str], list[Trial]]:

    ran = session.exec(select(Trial.mode).where(Trial.experiment_id == experiment.id, counts_for_alternation(),
                                                Trial.status != TrialStatus.QUEUED).order_by(col(Trial.id))).all()
    waiting = list(session.exec(select(Trial).where(Trial.experiment_id == experiment.id, Trial.status == TrialStatus.QUEUED)
                                .order_by(*queue_order())))
    return list(ran), waiting


def alternated_modes(ran: list[str], n_waiting: int, first_mode: str, control_mode: str | None) -> list[str]:
    """Pure rule: the modes of ``n_waiting`` trials that have not run, in queue order, after the trials that
    ran or run (``ran``, oldest first, aborted ones left out): each gets :func:`choose_mode` of the
    trials before it."""
    counts: dict[str, int] = {}
    for m in ran:
        counts[m] = counts.get(m, 0) + 1
    last = ran[-1] if ran else None
    out = []
    for _ in range(n_waiting):
        m = choose_mode(counts, last, first_mode, control_mode)
        counts[m] = counts.get(m, 0) + 1
        last = m
        out.append(m)
    return out


def realign_queued_modes(session: Session, experiment_id: int) -> list[Trial]:
    """After a removal, a move or an abort: give the experiment's queued trials, in queue order, the modes
    the alternation rule gives (:func:`alternated_modes`); the caller commits. Returns the trials changed."""
    exp = session.get(Experiment, experiment_id)
    if exp is None:
        return []
    ran, waiting = _ran_and_waiting(session, exp)
    changed = []
    for t, m in zip(waiting, alternated_modes(ran, len(waiting), exp.first_mode, exp.control_mode)):
        if t.mode != m:
            t.mode = m
            session.add(t)
            changed.append(t)
    return changed


def new_seed() -> int:
    """A fresh trial seed (stored with the trial, so the simulated trial can be replayed)."""
    return secrets.randbelow(2**31 - 1)


class FishTaken(Conflict):
    """A fish is held by a trial already (409; for "the next fish due", a race: pick again)."""


def queue_trials(session: Session, experiment: Experiment, fish: list[Fish], tank: str | None = None) -> list[Trial]:
    """Queue one trial per fish, each with the mode the alternation gives (per experiment, whatever tank
    runs it), to ``tank``'s queue (None: any tank); the caller commits.

    Raises Conflict if a fish is already held by a trial (nothing is added then).
    """
    for f in fish:
        held = holding_trial(session, f.id)
        if held is not None:
            raise FishTaken(
                f"fish {f.id} ({f.tag}) already has trial {held.id} ({held.status}) in experiment "
                f"{held.experiment_id}; each fish is tested once"
            )
    trials = []
    for f in fish:
        t = Trial(experiment_id=experiment.id, fish_id=f.id, mode=next_mode(session, experiment),
                  status=TrialStatus.QUEUED, seed=new_seed(), queued_tank=tank)
        session.add(t)
        session.flush()  # the next mode sees this trial
        trials.append(t)
    return trials


def pick_fish(session: Session, fish_ids: list[int] | None, count: int | None) -> list[Fish]:
    """The fish to queue: the listed ones (each must exist), or the next ``count`` due fish."""
    if fish_ids is not None:
        out = []
        for fid in fish_ids:
            f = session.get(Fish, fid)
            if f is None:
                raise NotFound(f"fish {fid} not found")
            out.append(f)
        return out
    due = due_fish(session, limit=count)
    if len(due) < (count or 1):
        if not due:
            registered = session.exec(select(func.count()).select_from(Fish)).one()
            if not registered:
                raise Conflict("no fish is registered yet: register the fish first (Fish page)")
            raise Conflict(f"every registered fish ({registered}) has a trial already: register new fish "
                           "to queue more")
        raise Conflict(f"only {len(due)} fish are due, asked for {count}")
    return due


__all__ = ["alternated_modes", "realign_queued_modes", "choose_mode", "due_fish", "next_mode", "pick_fish", "queue_trials",
           "holding_trial", "holds_fish", "trials_waiting"]


def queue_order():
    """ORDER BY of the queued trials: their rank (set when one is moved), else the order queued."""
    return (func.coalesce(col(Trial.queue_rank), col(Trial.id)), col(Trial.id))


def trials_waiting(engine, tank: str) -> bool:
    """Whether a queued trial waits for ``tank`` (queued to it, or to any tank)."""
    with Session(engine) as s:
        q = select(Trial.id).where(Trial.status == TrialStatus.QUEUED,
                                   col(Trial.queued_tank).is_(None) | (Trial.queued_tank == tank)).limit(1)
        return s.exec(q).first() is not None

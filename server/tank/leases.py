"""One driver per tank, whatever the services and their flags: a lease in the database per tank, and the
stops sent to a service that does not drive the tank (migration 0008).

- **The lease** (table ``tank_lease``): a row per tank with its ``holder`` (this service: host, port, pid
  and a random part, ``service_id``) and a heartbeat (``heartbeat_s``, renewed every ``HEARTBEAT_S``). A
  service takes the lease of a tank before it starts a trial there (``acquire``: free, its own, expired
  after ``LEASE_EXPIRES_S`` without a heartbeat, or held by a dead process on the same host) and gives it
  back once the trial's end is stored. Another service's start on that tank meanwhile is a 409 naming
  the holder. Recovery (a trial left ``running``) is done only for tanks whose lease is free, this
  service's or expired (``may_recover``): at start, and every ``RECOVER_EVERY_S`` for a holder that dies
  later.
- **Stops through another service** (table ``tank_command``): an emergency stop, stop or abort for a
  tank whose lease another live service holds is stored for that service (``send``); the holder polls
  every ``POLL_S``, takes the command, carries it out on its tank and stores the answer, which the
  sending service returns (or the holder's 404/409/503 with its reason).
"""

from __future__ import annotations

import logging
import os
import re
import secrets
import socket
import threading
import time
from typing import Any

from sqlalchemy import JSON, Column, Index, update
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlmodel import Field, Session, SQLModel, col, select

from controller.statuses import TrialStatus
from server.db import BOOKKEEPING
from server.errors import Conflict, NotFound, Unavailable

log = logging.getLogger("tankside.leases")

LEASE_EXPIRES_S = 5.0  # a lease whose heartbeat is older than this is free
HEARTBEAT_S = 1.0  # the holder renews its leases this often
POLL_S = 0.2  # the holder looks for commands sent through other services this often
RECOVER_EVERY_S = 2.0  # ... and for trials left running under an expired lease this often
TAKE_WITHIN_S = LEASE_EXPIRES_S + 1.0  # a command not taken by its holder within this is a 503
ANSWER_WITHIN_S = 45.0  # a taken command answers within this (a stop waits for the end to be stored)


class TankLease(SQLModel, table=True):
    __tablename__ = "tank_lease"

    tank: str = Field(primary_key=True, max_length=64)
    holder: str | None = Field(default=None, max_length=200)
    heartbeat_s: float = 0.0


class TankCommand(SQLModel, table=True):
    __tablename__ = "tank_command"
    __table_args__ = (Index("ix_tank_command_open", "holder", "done_s"),)

    id: int | None = Field(default=None, primary_key=True)
    tank: str = Field(max_length=64)
    trial_id: int | None = None
    kind: str = Field(max_length=16)  # estop | stop | abort
    sent_by: str = Field(max_length=200)
    holder: str = Field(max_length=200)
    created_s: float = 0.0
    taken_by: str | None = Field(default=None, max_length=200)
    done_s: float | None = None
    result: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON))
    error: str | None = Field(default=None, max_length=1000)
    status_code: int | None = None


def service_id(port: int) -> str:
    """This service as a lease names it: ``HOST:PORT/pidPID/RANDOM``."""
    return f"{socket.gethostname()}:{port}/pid{os.getpid()}/{secrets.token_hex(3)}"


_HOLDER = re.compile(r"^(?P<host>[^:/]*):\d*/pid(?P<pid>\d+)/")


def holder_alive(holder: str | None, heartbeat_s: float, now_s: float) -> bool:
    """The holder still holds: a heartbeat within LEASE_EXPIRES_S, and not a dead process of this host."""
    if not holder or now_s - heartbeat_s > LEASE_EXPIRES_S:
        return False
    m = _HOLDER.match(holder)
    if m and m["host"] == socket.gethostname() and int(m["pid"]) != os.getpid():
        try:
            os.kill(int(m["pid"]), 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
    return True


class LeaseKeeper:
    """This service's leases and its side of the commands; ``services``: the tank services by name."""

    def __init__(self, engine, me: str, services: dict) -> None:
        self.engine = engine
        self.me = me
        self.services = services
        self.held: set[str] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- the lease ---------------------------------------------------------------------------------
    def acquire(self, tank: str) -> None:
        """Take the lease of ``tank``, or Conflict naming the service that holds it."""
        for _ in range(3):
            with Session(self.engine) as s:
                now = time.time()
                row = s.get(TankLease, tank)
                if row is None:
                    s.add(TankLease(tank=tank, holder=self.me, heartbeat_s=now))
                    try:
                        s.commit()
                    except IntegrityError:  # another service inserted it meanwhile: look again
                        s.rollback()
                        continue
                elif row.holder == self.me or not holder_alive(row.holder, row.heartbeat_s, now):
                    taken = s.execute(update(TankLease).where(
                        TankLease.tank == tank, TankLease.heartbeat_s == row.heartbeat_s,
                        (TankLease.holder == row.holder) if row.holder else col(TankLease.holder).is_(None),
                    ).values(holder=self.me, heartbeat_s=now)).rowcount
                    s.commit()
                    if taken != 1:
                        continue
                else:
                    raise Conflict(self.held_elsewhere(tank, row.holder, now - row.heartbeat_s))
            with self._lock:
                self.held.add(tank)
            return
        raise Conflict(f"tank {tank}: another service is starting a trial there right now; retry")

    @staticmethod
    def held_elsewhere(tank: str, holder: str, age_s: float) -> str:
        return (f"tank {tank} is driven by the service {holder} (a trial is running or starting there; its "
                f"heartbeat {age_s:.1f} s ago); start trials on it there, or once its trial has ended")

    def release(self, tank: str) -> None:
        with self._lock:
            self.held.discard(tank)
        try:
            with Session(self.engine) as s:
                s.execute(update(TankLease).where(TankLease.tank == tank, TankLease.holder == self.me)
                          .values(holder=None))
                s.commit()
        except OperationalError as err:  # the database refuses: the lease expires by itself
            log.warning("the lease of tank %s was not given back (%s); it expires in %.0f s", tank,
                        str(err).splitlines()[0], LEASE_EXPIRES_S)

    def holder_elsewhere(self, tank: str) -> str | None:
        """The other live service that holds ``tank``'s lease, else None."""
        with Session(self.engine) as s:
            row = s.get(TankLease, tank)
        if row is None or row.holder in (None, self.me) or not holder_alive(row.holder, row.heartbeat_s, time.time()):
            return None
        return row.holder

    def may_recover(self, tank: str) -> bool:
        """A trial left running on ``tank`` may be recovered here: its lease is free or expired (not held
        by a live service, this one included: a lease of ours is a trial we run or are starting)."""
        with Session(self.engine) as s:
            row = s.get(TankLease, tank)
        return row is None or not holder_alive(row.holder, row.heartbeat_s, time.time())

    # -- commands through the database ------------------------------------------------------------
    def send(self, tank: str, kind: str, trial_id: int | None, holder: str) -> dict:
        """Have ``holder`` carry out ``kind`` on ``tank``; its answer, or its error as 404/409/503."""
        with Session(self.engine) as s:
            cmd = TankCommand(tank=tank, trial_id=trial_id, kind=kind, sent_by=self.me, holder=holder,
                              created_s=time.time())
            s.add(cmd)
            s.commit()
            cmd_id = cmd.id
        sent = time.monotonic()
        while True:
            time.sleep(0.05)
            with Session(self.engine) as s:
                cmd = s.get(TankCommand, cmd_id)
            waited = time.monotonic() - sent
            if cmd.done_s is not None:
                break
            if cmd.taken_by is None and waited > TAKE_WITHIN_S:
                with Session(self.engine) as s:  # withdrawn, unless it was taken meanwhile
                    gone = s.execute(update(TankCommand).where(TankCommand.id == cmd_id,
                                                               col(TankCommand.taken_by).is_(None))
                                     .values(taken_by="(withdrawn)", done_s=time.time())).rowcount
                    s.commit()
                if gone:
                    raise Unavailable(f"tank {tank} is driven by the service {holder}, which did not take the "
                                      f"{kind} within {TAKE_WITHIN_S:.0f} s; send it there")
            if waited > ANSWER_WITHIN_S:
                raise Unavailable(f"the service {holder} took the {kind} of tank {tank} but has not answered "
                                  f"within {ANSWER_WITHIN_S:.0f} s; GET the trial to see whether it ended")
        if cmd.status_code == 404:
            raise NotFound(cmd.error or "not found")
        if cmd.status_code == 409:
            raise Conflict(cmd.error or "conflict")
        if cmd.status_code != 200:
            raise Unavailable(cmd.error or f"the service {holder} could not carry out the {kind}")
        return {**(cmd.result or {}), "driven_by": holder}

    def _carry_out(self, cmd: TankCommand) -> None:
        code, result, error = 200, None, None
        try:
            svc = self.services.get(cmd.tank)
            if svc is None:
                raise NotFound(f"tank {cmd.tank!r} is not served by {self.me}")
            if cmd.kind == "estop":
                result = svc.emergency_stop()
            else:
                svc.stop(cmd.trial_id, abort=cmd.kind == "abort")
                result = {"tank": cmd.tank, "trial_id": cmd.trial_id}
        except NotFound as err:
            code, error = 404, str(err)
        except Conflict as err:
            code, error = 409, str(err)
        except Exception as err:  # noqa: BLE001 - the sender hears why
            code, error = 503, f"{type(err).__name__}: {err}"
        log.warning("tank %s: %s of trial %s sent through %s: %s", cmd.tank, cmd.kind, cmd.trial_id, cmd.sent_by,
                    error or "done")
        for _ in range(50):
            try:
                with Session(self.engine) as s:
                    s.execute(update(TankCommand).where(TankCommand.id == cmd.id).values(
                        done_s=time.time(), result=result, error=(error or None) and error[:1000],
                        status_code=code))
                    s.commit()
                return
            except OperationalError:
                time.sleep(0.2)

    # -- the keeper's thread: heartbeats, commands, recovery under expired leases -------------------
    def start(self, recover) -> None:
        """``recover(tank)``: recover the trials left running on a served tank (TankService.recover)."""
        self._recover = recover
        self._thread = threading.Thread(target=self._run, daemon=True, name="tankside-leases")
        self._thread.start()

    def _run(self) -> None:
        beat = recovered = 0.0
        while not self._stop.wait(POLL_S):
            now = time.monotonic()
            try:
                with self._lock:
                    held = sorted(self.held)
                if held and now - beat >= HEARTBEAT_S:
                    beat = now
                    with Session(self.engine, info={BOOKKEEPING: True}) as s:  # (leaves the GET cache valid)
                        n = s.execute(update(TankLease).where(TankLease.holder == self.me,
                                                              col(TankLease.tank).in_(held))
                                      .values(heartbeat_s=time.time())).rowcount
                        s.commit()
                    if n < len(held):
                        log.warning("a lease of %s was taken by another service (this one missed its "
                                    "heartbeats)", ", ".join(held))
                self._take_commands()
                if now - recovered >= RECOVER_EVERY_S:
                    recovered = now
                    self._recover_expired()
            except OperationalError as err:  # a locked or absent database: try again at the next poll
                log.debug("leases: %s", str(err).splitlines()[0])
            except Exception:  # noqa: BLE001 - the keeper keeps going
                log.exception("leases")

    def _take_commands(self) -> None:
        with Session(self.engine) as s:  # 5 times a second: a read; it commits only when it takes a command
            open_ = list(s.exec(select(TankCommand).where(TankCommand.holder == self.me,
                                                          col(TankCommand.taken_by).is_(None))))
            if not open_:
                return  # nothing written: the session ends without a commit (the GET cache stays valid)
            mine = []
            for cmd in open_:
                took = s.execute(update(TankCommand).where(TankCommand.id == cmd.id,
                                                           col(TankCommand.taken_by).is_(None))
                                 .values(taken_by=self.me)).rowcount
                if took:
                    mine.append(cmd)
            s.commit()
            for cmd in mine:
                s.refresh(cmd)
                s.expunge(cmd)
        for cmd in mine:
            threading.Thread(target=self._carry_out, args=(cmd,), daemon=True,
                             name=f"tankside-command-{cmd.id}").start()

    def _recover_expired(self) -> None:
        from server.models import Trial

        with Session(self.engine) as s:
            tanks = {t for t in s.exec(select(Trial.tank).where(Trial.status == TrialStatus.RUNNING))}
        for tank in sorted(tanks):
            svc = self.services.get(tank)
            if svc is None or svc.active is not None or not self.may_recover(tank):
                continue
            self._recover(svc, tank)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(0.5)  # (it may wait in the database: it is a daemon)
        if self.held:  # given back if the database answers within a second; else they expire by themselves
            giving = threading.Thread(target=lambda: [self.release(t) for t in sorted(self.held)], daemon=True)
            giving.start()
            giving.join(1.0)


__all__ = ["LEASE_EXPIRES_S", "LeaseKeeper", "TankCommand", "TankLease", "holder_alive", "service_id"]

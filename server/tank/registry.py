"""Several tanks on one service: the registry of tank services, one per tank record.

Each tank (a row of ``tank``, server/tank/models.py) has its own :class:`server.tank.service.TankService`: its
own trial worker, live hub (``/ws/live?tank=NAME``), running trial and prompts; one trial at a time per
tank, several tanks at once. What is shared holds across tanks by the database itself: the queue (a
trial runs on the tank it is started on), a fish held by at most one trial (``uq_trial_fish_held``),
at most one running trial per tank (``uq_trial_one_running`` on ``trial.tank``) and the mode alternation
per experiment (server/scheduling.py counts the experiment's trials, whatever tank runs them).

The tank ``default`` is made from ``tankside serve --tank ... --camera ...`` when it is missing, so the
single-tank commands work as before; once it exists only the options given (on the command line or in
the environment) change it, and the log says what changed: a second service (another room) on the same
database does not overwrite it. Requests that name no tank use it.

``--tanks NAME,...`` (``TANKSIDE_TANKS``): the tank records this service serves (default: every record).
Two services on one database each serve their own tanks; at start a service marks as interrupted only
the trials left running on the tanks it serves (and on tanks that are no records any more), never
another room's. Without ``default`` in the list, the first tank listed takes requests that name none.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, select

from controller.messages import TankPrompts
from controller.statuses import TrialStatus
from server.errors import Conflict, NotFound
from server.live import TelemetryHub
from server.models import Trial, utcnow
from server.tank.service import TankService
from server.tank.models import DEFAULT_TANK, TankRow, TankCreate, TankPublic, TankSetupError, TankUpdate, check_setup
from server.tank.leases import LeaseKeeper, service_id
from server.tank.paths import check_background, check_camera
from server.tank.setup import TankSetup

log = logging.getLogger("tankside.tanks")


class TankRegistry:
    """The tank services by name. Request threads call it; each service is thread-safe itself."""

    def __init__(self, settings, engine, default_hub: TelemetryHub, loop) -> None:
        self.settings = settings
        self.engine = engine
        self.default_hub = default_hub
        self.loop = loop
        self.data_dir = Path(settings.data_dir)
        self.services: dict[str, TankService] = {}
        self._lock = threading.Lock()
        # one driver per tank across services on one database (server/tank/leases.py)
        self.leases = LeaseKeeper(engine, service_id(settings.port), self.services)

    # -- start-up -------------------------------------------------------------------------------------
    def load(self) -> list[int]:
        """Make the default tank from the settings if missing, a service for every tank record it serves
        (``--tanks``, default all), and recover the trials a crash left running on those tanks (and on
        tanks that are no records any more). Returns the ids of the recovered trials."""
        wanted = list(dict.fromkeys(self.settings.split_list(self.settings.tanks))) or None
        with Session(self.engine) as s:
            if wanted is None or DEFAULT_TANK in wanted:
                self._default_record(s)
            rows = {r.name: r for r in s.exec(select(TankRow).order_by(TankRow.name))}
            if wanted is not None:
                missing = [n for n in wanted if n not in rows]
                if missing:
                    log.warning("--tanks: no tank record named %s (records: %s); create it (POST /api/tanks)",
                                ", ".join(missing), ", ".join(rows) or "none")
                served = [rows[n] for n in wanted if n in rows]
                if not served:
                    log.warning("--tanks names no tank record: serving the tank %s", DEFAULT_TANK)
                    self._default_record(s)
                    served = [s.exec(select(TankRow).where(TankRow.name == DEFAULT_TANK)).one()]
            else:
                served = list(rows.values())
            all_names = set(rows) | {r.name for r in served}
        names = [r.name for r in served]
        self.default_name = DEFAULT_TANK if DEFAULT_TANK in names else names[0]
        for r in served:
            self._add(r)
        if wanted is not None:
            log.info("serving the tanks %s (requests that name no tank: %s)", ", ".join(names), self.default_name)
        with Session(self.engine) as s:  # trials left running on tanks that are no longer records
            orphans = {t.tank for t in s.exec(select(Trial).where(Trial.status == TrialStatus.RUNNING))
                       if t.tank not in all_names}
        done = self.default.recover([self.default_name, *sorted(orphans)])
        for name, svc in self.services.items():
            if name != self.default_name:
                done += svc.recover()
        self.leases.start(lambda svc, tank: svc.recover([tank]))  # heartbeats, commands, expired leases
        return done

    # the serve options that make the default tank, and its record's fields
    DEFAULT_TANK_OPTIONS = (("tank", "kind"), ("camera", "camera"), ("tank_corners", "corners"),
                            ("robot_udp", "robot_udp"), ("background", "background"))

    def _default_record(self, s: Session) -> None:
        """Create the tank ``default`` from the serve options if it is missing; else set only the options
        that were given (command line or environment), saying in the log what changed."""
        st = self.settings
        values = {"kind": st.tank, "camera": st.camera, "corners": st.tank_corners, "robot_udp": st.robot_udp,
                  "background": None if st.background is None else str(Path(st.background).resolve())}
        given = {field: values[field] for option, field in self.DEFAULT_TANK_OPTIONS if option in st.model_fields_set}
        for attempt in (1, 2):  # two services starting together on one database: one inserts, one updates
            row = s.get(TankRow, DEFAULT_TANK)
            if row is None:
                row = TankRow(name=DEFAULT_TANK, description="the tank of `tankside serve --tank ...`", **values)
                changes = None
            else:
                changes = {k: (getattr(row, k), v) for k, v in given.items() if getattr(row, k) != v}
                for k, (_, v) in changes.items():
                    setattr(row, k, v)
                if changes:
                    row.updated_at = utcnow()
            s.add(row)
            try:
                s.commit()
                break
            except IntegrityError:  # the other service inserted it first: apply the options given to it
                s.rollback()
                if attempt == 2:
                    raise
        if changes is None:
            log.info("tank %s created from the serve options (%s)", DEFAULT_TANK, _describe(values))
        elif changes:
            log.warning("tank %s updated from the serve options given: %s", DEFAULT_TANK,
                        "; ".join(f"{k} {old!r} -> {new!r}" for k, (old, new) in changes.items()))
        else:
            log.info("tank %s kept as stored (%s)", DEFAULT_TANK, _describe({k: getattr(row, k) for k in values}))

    def _setup(self, row: TankRow) -> tuple[TankSetup, object]:
        setup = TankSetup.from_record(row, self.settings.sim_speed, self.data_dir)
        if row.name == DEFAULT_TANK and self.settings.sim_speed:
            setup = TankSetup(**{**setup.__dict__, "sim_speed": self.settings.sim_speed})
        return setup, setup.config(self.settings.config_path)

    def _add(self, row: TankRow) -> TankService:
        setup, cfg = self._setup(row)
        hub = self.default_hub if row.name == self.default_name else TelemetryHub()
        if hub is not self.default_hub:  # every tank's trial ends reach the results cache
            hub.trial_subscribers = self.default_hub.trial_subscribers
            hub.lab_clients = self.default_hub.lab_clients  # and every page gets every tank's prompts
        svc = TankService(self.settings, self.engine, hub, cfg, self.loop, setup, leases=self.leases)
        self.services[row.name] = svc
        return svc

    # -- look-ups -------------------------------------------------------------------------------------
    default_name: str = DEFAULT_TANK  # the tank of requests that name none (``--tanks`` without default: the first)

    @property
    def default(self) -> TankService:
        return self.services[self.default_name]

    def get(self, name: str | None) -> TankService:
        if name is None:
            return self.default
        svc = self.services.get(name)
        if svc is None:
            raise NotFound(f"tank {name!r} not found (tanks: {', '.join(sorted(self.services))})")
        return svc

    def for_trial(self, trial_id: int) -> TankService:
        """The service running ``trial_id`` (or that ran it last), else the tank stored with the trial."""
        for svc in list(self.services.values()):
            a = svc.active
            if a is not None and a.trial_id == trial_id:
                return svc
        with Session(self.engine) as s:
            trial = s.get(Trial, trial_id)
        if trial is not None and trial.tank in self.services:
            return self.services[trial.tank]
        return self.default

    def prompts_everywhere(self) -> list[TankPrompts]:
        """The ``prompts`` message of every tank served (the hello's ``prompts``)."""
        return [svc.prompts_message() for svc in list(self.services.values())]

    # -- records --------------------------------------------------------------------------------------
    def public(self, name: str) -> TankPublic:
        with Session(self.engine) as s:
            row = s.get(TankRow, name)
            if row is None:
                raise NotFound(f"tank {name!r} not found")
            return self._public(row)

    def all_public(self) -> list[TankPublic]:
        with Session(self.engine) as s:
            return [self._public(r) for r in s.exec(select(TankRow).order_by(TankRow.name)) if r.name in self.services]

    def _public(self, row: TankRow) -> TankPublic:
        return TankPublic.model_validate(row, update={"default": row.name == self.default_name,
                                                      "live": overview(self.services[row.name])})

    def create(self, body: TankCreate) -> TankPublic:
        with self._lock:
            with Session(self.engine) as s:
                if s.get(TankRow, body.name) is not None or body.name in self.services:
                    raise Conflict(f"tank {body.name!r} exists already; choose another name or PATCH it")
                fields = body.model_dump()
                fields["background"] = check_background(self.data_dir, fields["background"])
                check_camera(self.data_dir, fields["camera"])
                row = TankRow(**fields)
                try:
                    self._setup(row)
                except ValueError as err:  # bad configuration overrides
                    raise TankSetupError(str(err)) from None
                s.add(row)
                s.commit()
                s.refresh(row)
                self._add(row)
                return self._public(row)

    def update(self, name: str, body: TankUpdate) -> TankPublic:
        changes = body.model_dump(exclude_unset=True)
        if "record_video" in changes and changes["record_video"] is None:  # null: unchanged (the column is not null)
            del changes["record_video"]
        with self._lock:
            svc = self.get(name)
            with Session(self.engine) as s:
                row = s.get(TankRow, name)
                if row is None:
                    raise NotFound(f"tank {name!r} not found")
                if svc.active is not None:
                    raise Conflict(f"tank {name} is running trial {svc.active.trial_id}; change it between trials")
                if changes.get("background"):
                    changes["background"] = check_background(self.data_dir, changes["background"])
                if changes.get("camera"):
                    check_camera(self.data_dir, changes["camera"])
                merged = {**row.model_dump(), **changes}
                for k in ("camera", "corners", "robot_udp", "background"):
                    merged[k] = merged.get(k) or None
                check_setup(merged["kind"], merged["camera"], merged["corners"], merged["robot_udp"], merged["config"])
                for k, v in changes.items():
                    setattr(row, k, merged[k] if k in merged else v)
                row.updated_at = utcnow()
                setup, cfg = self._setup(row)
                s.add(row)
                s.commit()
                s.refresh(row)
                svc.configure(setup, cfg)
                return self._public(row)

    def delete(self, name: str) -> None:
        with self._lock:
            svc = self.get(name)
            if name == self.default_name:
                raise Conflict("the default tank is the one of `tankside serve --tank ...`; it cannot be deleted")
            if svc.active is not None:
                raise Conflict(f"tank {name} is running trial {svc.active.trial_id}; stop it before deleting the tank")
            with Session(self.engine) as s:
                row = s.get(TankRow, name)
                if row is not None:
                    s.delete(row)
                    s.commit()
            del self.services[name]
        svc.shutdown()

    # -- shutdown -------------------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Every tank's shutdown at once (each within SHUTDOWN_WITHIN_S; heartbeats go on meanwhile),
        then the leases' (given back if the database answers within a second)."""
        threads = [threading.Thread(target=svc.shutdown, daemon=True) for svc in self.services.values()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        self.leases.stop()

    def emergency_stop(self, name: str) -> dict:
        """The emergency stop of tank ``name``: by its service here, or, for a tank this service does not
        serve, through the database by the service that drives it (server/tank/leases.py)."""
        if name in self.services:
            return self.services[name].emergency_stop()
        holder = self.leases.holder_elsewhere(name)
        if holder is None:
            self.get(name)  # 404 naming the tanks
        return self.leases.send(name, "estop", None, holder)


def _describe(values: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in values.items() if v is not None)


def overview(svc: TankService) -> dict:
    """One tank at a glance (the live page's overview): state, trial, trial clock, prompts waiting."""
    a = svc.active
    last = svc.hub.last
    state = "idle"
    if a is not None:
        state = "ending" if a.ended is not None else TrialStatus.RUNNING
    health = svc.health or {}
    tracking = health.get("tracking") or {}
    return {
        "state": state,
        "kind": svc.kind,
        "trial_id": a.trial_id if a is not None else None,
        "last_trial_id": svc.last_trial_id,
        "mode": a.mode if a is not None else None,
        "stage": last["stage"] if (last and a is not None) else None,
        "trial_time_s": last["trial_time_s"] if (last and a is not None) else None,
        "t_s": last["t_s"] if (last and a is not None) else None,
        "prompts_waiting": [] if a is None else [p.kind for p in list(a.pending_prompts)],
        "camera": a is not None and a.camera,  # the running trial gives camera pictures
        "link": health.get("link") if a is not None else None,
        "tracking_poor": bool(tracking.get("poor")) if a is not None else False,
    }


__all__ = ["TankRegistry", "overview"]

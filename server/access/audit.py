"""The audit log: who (the token's name, server/access/tokens.py) changed what and when.

:class:`AuditTrail` (pure ASGI middleware, just inside the gate of server/access/gate.py) writes one
``audit_entry`` row for each change the service accepted (a 2xx answer to POST, PATCH or DELETE under
/api/): the action (register, edit, delete, body-size, create, queue, start, stop, abort, acknowledge,
note), the resource (fish, experiment, trial) and its id (for a queued trial, each id the answer names).
The rows go through the durable writer (server/durable.py), so a locked database delays them but does
not lose them; they are stored before the answer is sent (:class:`AuditTrail`). A request that changed
nothing (409, e.g. the second of two simultaneous aborts) has none. ``GET /api/audit`` lists them; ``GET /api/trials/{id}/audit`` a trial's (the trial page).
"""

from __future__ import annotations

import asyncio
import json
import logging
import re

from fastapi import APIRouter, Query
from sqlmodel import Session, col, select

from server.access.tokens import ANONYMOUS, AuditEntry, AuditEntryPublic
from server.deps import AuthDep, SessionDep
from server.ids import TrialId
from server.errors import NotFound
from server.models import Trial, utcnow

log = logging.getLogger("tankside.audit")

CHANGING = frozenset({"POST", "PATCH", "PUT", "DELETE"})
CAPTURE_LIMIT_BYTES = 256 * 1024

# (method, path pattern, resource, action); ids from the path, else from the answer's "id"(s)
ACTIONS: tuple[tuple[str, re.Pattern, str, str], ...] = tuple(
    (m, re.compile(p), r, a) for m, p, r, a in (
        ("POST", r"^/api/fish$", "fish", "register"),
        ("PATCH", r"^/api/fish/(\d+)$", "fish", "edit"),
        ("DELETE", r"^/api/fish/(\d+)$", "fish", "delete"),
        ("POST", r"^/api/fish/(\d+)/body-sizes$", "fish", "body-size"),
        ("POST", r"^/api/experiments$", "experiment", "create"),
        ("PATCH", r"^/api/experiments/(\d+)$", "experiment", "edit"),
        ("DELETE", r"^/api/experiments/(\d+)$", "experiment", "delete"),
        ("POST", r"^/api/experiments/\d+/trials(/batch)?$", "trial", "queue"),
        ("PATCH", r"^/api/trials/(\d+)$", "trial", "edit"),
        ("POST", r"^/api/trials/(\d+)/start$", "trial", "start"),
        ("POST", r"^/api/trials/(\d+)/stop$", "trial", "stop"),
        ("POST", r"^/api/trials/(\d+)/abort$", "trial", "abort"),
        ("POST", r"^/api/trials/(\d+)/events$", "trial", "event"),
        # tanks are named, not numbered: the name is in the entry's path (create: in the answer's path)
        ("POST", r"^/api/tanks$", "tank", "create"),
        ("PATCH", r"^/api/tanks/([^/]+)$", "tank", "edit"),
        ("DELETE", r"^/api/tanks/([^/]+)$", "tank", "delete"),
        ("POST", r"^/api/tanks/([^/]+)/estop$", "tank", "estop"),
        ("POST", r"^/api/tanks/([^/]+)/background$", "tank", "background"),
    ))


def classify(method: str, path: str) -> tuple[str, str, int | None, bool]:
    """(resource, action, id from the path, whether the ids come from the answer)."""
    for m, pattern, resource, action in ACTIONS:
        if m != method:
            continue
        hit = pattern.match(path)
        if hit:
            group = hit.group(1) if hit.groups() else None
            if group is not None and group.isdigit():
                return resource, action, int(group), False
            return resource, action, None, resource != "tank" and action in ("register", "create", "queue")
    return "other", method.lower(), None, False


def _ids(body: bytes) -> list[int]:
    try:
        data = json.loads(body)
    except ValueError:
        return []
    items = data if isinstance(data, list) else [data]
    return [i["id"] for i in items if isinstance(i, dict) and isinstance(i.get("id"), int)]


def _event_action(body: bytes) -> str:
    try:
        kind = json.loads(body).get("type")
    except (ValueError, AttributeError):
        return "event"
    return "note" if kind == "note" else "acknowledge"


def _trial_edit_action(body: bytes) -> str:
    """exclude / include (the results' exclusions, with the reason) or session (session fields)."""
    try:
        data = json.loads(body)
    except ValueError:
        return "edit"
    if not isinstance(data, dict):
        return "edit"
    if data.get("excluded") is True:
        return "exclude"  # (the reason is on the trial)
    if data.get("excluded") is False:
        return "include"
    return "session"


def entries_for(actor: str, method: str, path: str, status: int, request_body: bytes,
                response_body: bytes) -> list[AuditEntry]:
    resource, action, rid, ids_in_answer = classify(method, path)
    if action == "event":
        action = _event_action(request_body)
    elif resource == "trial" and action == "edit":
        action = _trial_edit_action(request_body)
    ids = _ids(response_body) if ids_in_answer else [rid]
    if resource == "tank" and action == "create":  # the entry names the tank made: its path
        try:
            path = f"{path}/{json.loads(response_body)['name']}"
        except (ValueError, KeyError, TypeError):
            pass
    now = utcnow()
    return [AuditEntry(at=now, actor=actor, action=action, resource=resource, resource_id=i, method=method,
                       path=path[:500], status=status) for i in (ids or [None])]


def store_entries(engine, entries: list[AuditEntry]) -> None:
    with Session(engine) as s:
        for e in entries:
            s.add(AuditEntry.model_validate(e))
        s.commit()


AUDIT_WAIT_S = 5.0  # how long an answer waits for its audit entry to be stored (a locked database: longer)


class AuditTrail:
    """Writes the entries of an accepted change *before* the answer goes out: a 2xx answer's messages are
    held until its entries are stored (at most :data:`AUDIT_WAIT_S`; while the database refuses, the
    durable writer keeps retrying and the answer goes out without waiting longer), so a client that
    reads the audit log right after the answer finds the entry. Other answers pass through at once."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        method = scope.get("method", "")
        if scope["type"] != "http" or method not in CHANGING or not scope.get("path", "").startswith("/api/"):
            await self.app(scope, receive, send)
            return
        status = 0
        request_body = bytearray()
        response_body = bytearray()
        held: list[dict] = []  # a 2xx answer's messages, until its entries are stored

        async def capture_receive():
            msg = await receive()
            if msg["type"] == "http.request" and len(request_body) < CAPTURE_LIMIT_BYTES:
                request_body.extend(msg.get("body", b""))
            return msg

        async def capture_send(message):
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            elif message["type"] == "http.response.body" and len(response_body) < CAPTURE_LIMIT_BYTES:
                response_body.extend(message.get("body", b""))
            if not 200 <= status < 300:
                await send(message)
                return
            held.append(message)
            if message["type"] == "http.response.body" and not message.get("more_body", False):
                await self._store(scope, method, status, bytes(request_body), bytes(response_body))
                for m in held:
                    await send(m)
                held.clear()

        await self.app(scope, capture_receive, capture_send)
        for m in held:  # (an app that never sent its last body part)
            await send(m)

    @staticmethod
    async def _store(scope, method: str, status: int, request_body: bytes, response_body: bytes) -> None:
        state = scope["app"].state
        writer = getattr(state, "writer", None)
        if writer is None:
            return
        actor = scope.get("state", {}).get("actor", ANONYMOUS)
        entries = entries_for(actor, method, scope["path"], status, request_body, response_body)
        stored = writer.submit(store_entries, state.engine, entries, what=f"the audit entry of {method} {scope['path']}")
        try:
            await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(stored)), AUDIT_WAIT_S)
        except asyncio.TimeoutError:
            log.warning("the audit entry of %s %s is not stored yet; answering, the writer keeps retrying",
                        method, scope["path"])
        except Exception:  # noqa: BLE001 - logged by the writer; the change itself is done
            pass


router = APIRouter(tags=["audit"], dependencies=[AuthDep])


@router.get("/api/audit", response_model=list[AuditEntryPublic])
async def list_audit(session: SessionDep, resource: str | None = Query(None, max_length=16),
                     actor: str | None = Query(None, max_length=64),
                     limit: int = Query(500, ge=1, le=5000)):
    """The audit log, newest first: who changed what and when."""
    q = select(AuditEntry)
    if resource is not None:
        q = q.where(AuditEntry.resource == resource)
    if actor is not None:
        q = q.where(AuditEntry.actor == actor)
    return list(session.exec(q.order_by(col(AuditEntry.id).desc()).limit(limit)))


@router.get("/api/trials/{trial_id}/audit", response_model=list[AuditEntryPublic])
async def trial_audit(trial_id: TrialId, session: SessionDep):
    """Who queued, started, stopped, aborted, acknowledged or annotated this trial, oldest first."""
    if session.get(Trial, trial_id) is None:
        raise NotFound(f"trial {trial_id} not found")
    return list(session.exec(select(AuditEntry).where(AuditEntry.resource == "trial",
                                                      AuditEntry.resource_id == trial_id)
                             .order_by(col(AuditEntry.id))))

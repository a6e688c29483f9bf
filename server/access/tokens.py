"""Who may change (and, beyond loopback, read) the service's data: named access tokens, and the audit log
that names the person behind every change.

- ``api_token``: one row per person's token (``tankside token create NAME``). Only the token's SHA-256 is
  stored; the token itself is printed once, when it is made. A revoked token keeps its row, so the audit
  log still names its owner.
- ``audit_entry``: who (the token's name) did what (``action`` on ``resource`` ``resource_id``) and when,
  written for every change the service accepted (server/access/audit.py).

The service's own token (``--token``, ``TANKSIDE_TOKEN`` or ``TANKSIDE_TOKEN_FILE``) is named
:data:`SERVICE_TOKEN_NAME`; without any token (loopback only) changes are logged as :data:`ANONYMOUS`.
The tables are created by migrations/versions/0003_audit.py.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
import threading
import time
from datetime import datetime

from sqlalchemy import Index
from sqlmodel import Field, Session, SQLModel, col, select

from server.models import UTCDateTime, utcnow

SERVICE_TOKEN_NAME = "service"
ANONYMOUS = "anonymous"
TOKEN_NAME_RULE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._@-]{0,63}$")
TOKEN_CACHE_S = 2.0  # a token made or revoked by `tankside token` counts within this time


class ApiToken(SQLModel, table=True):
    """A person's access token: its name and the SHA-256 of the token (the token itself is not stored)."""

    __tablename__ = "api_token"

    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(max_length=64, index=True)
    token_sha256: str = Field(max_length=64, unique=True)
    created_at: datetime = Field(default_factory=utcnow)
    revoked_at: datetime | None = None


class AuditEntry(SQLModel, table=True):
    """One accepted change: who (``actor``, a token's name), what and when."""

    __tablename__ = "audit_entry"
    __table_args__ = (Index("ix_audit_entry_resource", "resource", "resource_id"),)

    id: int | None = Field(default=None, primary_key=True)
    at: datetime = Field(default_factory=utcnow)
    actor: str = Field(max_length=64)
    action: str = Field(max_length=32)  # register, edit, delete, create, queue, start, stop, abort, ...
    resource: str = Field(max_length=16)  # fish, experiment, trial
    resource_id: int | None = None
    method: str = Field(max_length=8)
    path: str = Field(max_length=500)
    status: int


class AuditEntryPublic(SQLModel):
    id: int
    at: UTCDateTime
    actor: str
    action: str
    resource: str
    resource_id: int | None
    method: str
    path: str
    status: int


class TokenError(ValueError):
    """A token name that cannot be used; the message says why."""


def token_sha256(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


def check_name(name: str) -> str:
    if not TOKEN_NAME_RULE.match(name or ""):
        raise TokenError(f"token name {name!r}: use 1-64 letters, digits, '.', '_', '@' or '-', "
                         "starting with a letter or digit")
    if name in (SERVICE_TOKEN_NAME, ANONYMOUS):
        raise TokenError(f"token name {name!r} is reserved; choose a person's name")
    return name


def create_token(session: Session, name: str) -> str:
    """Make a token for ``name`` (no other active token may have that name); returns the token."""
    check_name(name)
    if active_token(session, name) is not None:
        raise TokenError(f"{name!r} has an active token already; revoke it first (tankside token revoke {name})")
    token = "tks_" + secrets.token_urlsafe(32)
    session.add(ApiToken(name=name, token_sha256=token_sha256(token)))
    session.commit()
    return token


def active_token(session: Session, name: str) -> ApiToken | None:
    return session.exec(select(ApiToken).where(ApiToken.name == name, col(ApiToken.revoked_at).is_(None))).first()


def revoke_token(session: Session, name: str) -> None:
    row = active_token(session, name)
    if row is None:
        raise TokenError(f"no active token named {name!r} (see tankside token list)")
    row.revoked_at = utcnow()
    session.add(row)
    session.commit()


def list_tokens(session: Session) -> list[ApiToken]:
    return list(session.exec(select(ApiToken).order_by(col(ApiToken.id))))


class TokenCheck:
    """Names the person behind a bearer token: the service's token, or an active named token.

    The named tokens' hashes are read from the database at most every :data:`TOKEN_CACHE_S` (in a thread,
    never on the event loop); if the database does not answer, the last list read stays in use.
    """

    def __init__(self, service_token: str | None) -> None:
        self.service_token = service_token
        self._named: dict[str, str] = {}  # sha256 -> name
        self._revoked: dict[str, str] = {}  # sha256 -> name, of revoked tokens (refused even where none is needed)
        self._read_at = -1e9
        self._lock = threading.Lock()
        self.engine = None

    @property
    def enabled(self) -> bool:
        """Changes need a token once the service has one or any person has an active token."""
        return self.service_token is not None or bool(self._named)

    def stale(self) -> bool:
        return self.engine is not None and time.monotonic() - self._read_at >= TOKEN_CACHE_S

    def refresh(self, force: bool = False) -> None:
        """Re-read the active named tokens if the last read is older than TOKEN_CACHE_S, or now with
        ``force`` (any thread)."""
        if self.engine is None or (not force and time.monotonic() - self._read_at < TOKEN_CACHE_S):
            return
        with self._lock:
            if not force and time.monotonic() - self._read_at < TOKEN_CACHE_S:
                return
            try:
                with Session(self.engine) as s:
                    rows = s.exec(select(ApiToken.token_sha256, ApiToken.name, ApiToken.revoked_at)).all()
                self._named = {h: n for h, n, revoked in rows if revoked is None}
                self._revoked = {h: n for h, n, revoked in rows if revoked is not None}
            except Exception:  # noqa: BLE001 - keep the last list while the database does not answer
                pass
            self._read_at = time.monotonic()

    def still_active(self, sha256: str) -> bool:
        """The named token with this hash is not revoked (read from the database now; True while the
        database does not answer, as the cached list stays in use then)."""
        if self.engine is None:
            return True
        try:
            with Session(self.engine) as s:
                row = s.exec(select(ApiToken.id).where(ApiToken.token_sha256 == sha256,
                                                       col(ApiToken.revoked_at).is_(None))).first()
        except Exception:  # noqa: BLE001
            return True
        return row is not None

    @staticmethod
    def given(authorization: str | None) -> str | None:
        """The token of ``Authorization: Bearer <token>``."""
        scheme, _, given = (authorization or "").partition(" ")
        return given.strip() if scheme.lower() == "bearer" and given.strip() else None

    def revoked(self, authorization: str) -> str | None:
        """The owner's name if ``Authorization: Bearer <token>`` offers a revoked token, else None."""
        given = self.given(authorization)
        return None if given is None else self._revoked.get(token_sha256(given))

    def identify(self, authorization: str) -> str | None:
        """The name behind ``Authorization: Bearer <token>``, None if it names no valid token."""
        scheme, _, given = authorization.partition(" ")
        if scheme.lower() != "bearer" or not given:
            return None
        given = given.strip()
        if self.service_token is not None and hmac.compare_digest(given.encode(), self.service_token.encode()):
            return SERVICE_TOKEN_NAME
        return self._named.get(token_sha256(given))

"""Request dependencies: the database session, the tank service, the telemetry hub, the access check."""

from __future__ import annotations

import hmac
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from server.errors import Conflict
from server.live import TelemetryHub
from server.settings import Settings
from server.tank import TankService

READ_METHODS = ("GET", "HEAD", "OPTIONS")


# The dependencies are async on purpose: FastAPI runs sync ones in its thread pool, and each hop to a
# thread costs far more than these few lines (on a loaded machine, milliseconds).
async def get_session(request: Request) -> AsyncIterator[Session]:
    """One session per request; a request that fails is rolled back, so it changes nothing."""
    with Session(request.app.state.engine) as session:
        try:
            yield session
        except Exception:
            session.rollback()
            raise


async def get_tank(request: Request) -> TankService:
    return request.app.state.tank


async def get_hub(request: Request) -> TelemetryHub:
    return request.app.state.hub


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


SessionDep = Annotated[Session, Depends(get_session)]
TankDep = Annotated[TankService, Depends(get_tank)]
HubDep = Annotated[TelemetryHub, Depends(get_hub)]
SettingsDep = Annotated[Settings, Depends(get_settings)]


async def require_token(request: Request) -> None:
    """With a token configured, every changing request needs ``Authorization: Bearer <token>``."""
    token = request.app.state.settings.token
    if token is None or request.method in READ_METHODS:
        return
    given = request.headers.get("authorization", "")
    if not hmac.compare_digest(given.encode(), f"Bearer {token}".encode()):
        raise HTTPException(
            status_code=401,
            detail="this request changes data and needs the header 'Authorization: Bearer <token>' "
            "with the service's token",
            headers={"WWW-Authenticate": "Bearer"},
        )


AuthDep = Depends(require_token)


def commit_or_409(session: Session, conflict: str) -> None:
    """Commit; if the database refuses it (a unique or partial index), roll back and raise Conflict
    (409) with ``conflict``, so that a failed request changes nothing."""
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise Conflict(conflict) from None

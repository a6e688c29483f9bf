"""Request dependencies: the database session, the tank service, the telemetry hub, the access check."""

from __future__ import annotations

import hmac
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlmodel import Session

from server.live import TelemetryHub
from server.settings import ServiceConfig
from server.tank import TankService

READ_METHODS = ("GET", "HEAD", "OPTIONS")


def get_session(request: Request) -> Iterator[Session]:
    """One session per request; a request that fails is rolled back, so it changes nothing."""
    with Session(request.app.state.engine) as session:
        try:
            yield session
        except Exception:
            session.rollback()
            raise


def get_tank(request: Request) -> TankService:
    return request.app.state.tank


def get_hub(request: Request) -> TelemetryHub:
    return request.app.state.hub


def get_settings(request: Request) -> ServiceConfig:
    return request.app.state.settings


SessionDep = Annotated[Session, Depends(get_session)]
TankDep = Annotated[TankService, Depends(get_tank)]
HubDep = Annotated[TelemetryHub, Depends(get_hub)]
SettingsDep = Annotated[ServiceConfig, Depends(get_settings)]


def require_token(request: Request) -> None:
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

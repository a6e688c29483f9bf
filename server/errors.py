"""The service's errors and how each becomes an HTTP answer, in one place.

Code anywhere in the service raises :class:`NotFound` (404), :class:`Conflict` (409) or
:class:`Unavailable` (503, retry later) with a message that says what to do; :func:`install_error_handlers`
turns them, request validation errors (422, one ``field: reason`` per problem), database integrity errors
(409) and a database that is locked, full or read-only (503 with ``Retry-After``) into JSON
``{"detail": ...}``. Routes do not translate errors themselves. Anything else is answered by the gate
(server/access/gate.py) as a JSON 500 that keeps the connection.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sqlalchemy.exc import IntegrityError, OperationalError
from starlette.responses import JSONResponse  # what fastapi.responses re-exports, without importing FastAPI

if TYPE_CHECKING:  # the exceptions are raised outside the service too (the tank's leases in `tankside` commands)
    from fastapi import FastAPI, Request
    from fastapi.exceptions import RequestValidationError

RETRY_AFTER_S = 5


class Conflict(Exception):
    """The request conflicts with what is stored or running (HTTP 409)."""


class NotFound(Exception):
    """An id that does not exist (HTTP 404)."""


class Unavailable(Exception):
    """The request cannot be done now but can be retried (HTTP 503 with Retry-After)."""


def database_problem(err: OperationalError) -> str:
    """What a refused database write means, in words (locked, full, read-only)."""
    return describe_database_error(str(getattr(err, "orig", err)))


def describe_database_error(message: str) -> str:
    text = (message.splitlines() or [""])[0].lower()
    if "locked" in text or "busy" in text:
        why = "the database is locked by another program"
    elif "full" in text or "no space" in text:
        why = "the data disk is full"
    elif "readonly" in text or "read-only" in text:
        why = "the database file is read-only"
    else:
        why = f"the database did not answer ({text})"
    return why


def _field(loc) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path")]
    return ".".join(parts) or "body"


def _reason(msg: str) -> str:
    return msg.removeprefix("Value error, ")


async def _not_found(_request: Request, exc: NotFound) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=404)


async def _conflict(_request: Request, exc: Conflict) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=409)


async def _unavailable(_request: Request, exc: Unavailable) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=503, headers={"Retry-After": str(RETRY_AFTER_S)})


async def _database_error(_request: Request, exc: OperationalError) -> JSONResponse:
    detail = f"{database_problem(exc)}; nothing was changed by this request: retry it in a few seconds"
    return JSONResponse({"detail": detail}, status_code=503, headers={"Retry-After": str(RETRY_AFTER_S)})


async def _overflow(_request: Request, _exc: OverflowError) -> JSONResponse:
    # a number the database cannot hold (an id beyond 2^63) that reached it before validation
    detail = "a number in the request is out of range (ids are below 2^53)"
    return JSONResponse({"detail": detail, "errors": [{"field": "path", "reason": detail}]}, status_code=422)


async def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = [{"field": _field(e.get("loc", ())), "reason": _reason(e.get("msg", "invalid"))} for e in exc.errors()]
    detail = "; ".join(f"{e['field']}: {e['reason']}" for e in errors)
    return JSONResponse({"detail": detail, "errors": errors}, status_code=422)


async def _integrity_error(_request: Request, exc: IntegrityError) -> JSONResponse:
    return JSONResponse({"detail": f"conflicts with stored data: {str(exc.orig).splitlines()[0]}"}, status_code=409)


def install_error_handlers(app: FastAPI) -> None:
    from fastapi.exceptions import RequestValidationError

    app.add_exception_handler(NotFound, _not_found)
    app.add_exception_handler(Conflict, _conflict)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(IntegrityError, _integrity_error)
    app.add_exception_handler(Unavailable, _unavailable)
    app.add_exception_handler(OperationalError, _database_error)
    app.add_exception_handler(OverflowError, _overflow)

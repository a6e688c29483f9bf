"""The service's errors and how each becomes an HTTP answer, in one place.

Code anywhere in the service raises :class:`NotFound` (404) or :class:`Conflict` (409) with a message
that says what to do; :func:`install_error_handlers` turns them, request validation errors (422, one
``field: reason`` per problem) and database integrity errors (409) into JSON ``{"detail": ...}``.
Routes do not translate errors themselves.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import IntegrityError


class Conflict(Exception):
    """The request conflicts with what is stored or running (HTTP 409)."""


class NotFound(Exception):
    """An id that does not exist (HTTP 404)."""


def _field(loc) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path")]
    return ".".join(parts) or "body"


def _reason(msg: str) -> str:
    return msg.removeprefix("Value error, ")


async def _not_found(_request: Request, exc: NotFound) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=404)


async def _conflict(_request: Request, exc: Conflict) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=409)


async def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = [{"field": _field(e.get("loc", ())), "reason": _reason(e.get("msg", "invalid"))} for e in exc.errors()]
    detail = "; ".join(f"{e['field']}: {e['reason']}" for e in errors)
    return JSONResponse({"detail": detail, "errors": errors}, status_code=422)


async def _integrity_error(_request: Request, exc: IntegrityError) -> JSONResponse:
    return JSONResponse({"detail": f"conflicts with stored data: {str(exc.orig).splitlines()[0]}"}, status_code=409)


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(NotFound, _not_found)
    app.add_exception_handler(Conflict, _conflict)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(IntegrityError, _integrity_error)

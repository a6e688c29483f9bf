"""What the API document (GET /openapi.json) says about errors: the same bodies the service sends.

Every error is JSON ``{"detail": "<what to fix>"}``; a 422 adds ``errors``, one ``{field, reason}`` per
problem (server/errors.py). Every operation documents the statuses the gate (server/access/gate.py) and
the error handlers can answer: 401 (token), 403 (another web origin), 404, 409, 413 (body too large),
415 (not JSON), 421 (host name), 422, 503 (database locked or full: retry). Cross-field rules of the
request bodies are in their schemas (server/models.py, ``json_schema_extra``).
"""

from __future__ import annotations

from pydantic import BaseModel


class ErrorBody(BaseModel):
    detail: str


class FieldProblem(BaseModel):
    field: str
    reason: str


class ValidationErrorBody(BaseModel):
    detail: str
    errors: list[FieldProblem] = []


def _r(description: str, model=ErrorBody) -> dict:
    return {"model": model, "description": description}


ERROR_RESPONSES: dict[int | str, dict] = {
    400: _r("the request is malformed"),
    401: _r("a token is needed: 'Authorization: Bearer <token>'"),
    403: _r("requests from another web origin may not change data"),
    404: _r("no such id"),
    409: _r("conflicts with what is stored or running"),
    413: _r("the request body is too large"),
    415: _r("the request body must be JSON (Content-Type: application/json)"),
    421: _r("the service does not answer to this host name"),
    422: _r("the request does not validate: one field: reason per problem", ValidationErrorBody),
    503: _r("the database is locked or full, or a trial's end is not stored yet: retry (Retry-After)"),
}


def one_of_required(*names: str) -> dict:
    """JSON schema: exactly one of the fields ``names`` is given."""
    return {"oneOf": [{"required": [n], "not": {"anyOf": [{"required": [m]} for m in names if m != n]}}
                      for n in names]}

"""RFC 9457 problem details: every error the API answers is ``application/problem+json``.

Handlers turn FastAPI's validation errors, Starlette's HTTP errors, the store's
:class:`NotFoundError`, the service's errors (bad input 422, not found 404, conflict 409,
busy 503 with ``Retry-After``) and anything unexpected into problem documents; an unexpected
error answers a bare 500 problem (the traceback goes to the log, never to the client).
"""

from __future__ import annotations

import logging
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from prreach_gcs.service import errors
from prreach_gcs.service.errors import ServiceError
from prreach_gcs.store import NotFoundError

__all__ = ["PROBLEM_JSON", "ProblemError", "install_problem_handlers", "problem_response"]

log = logging.getLogger(__name__)

PROBLEM_JSON = "application/problem+json"
# The service's errors as answers (the first that matches; ServiceError itself is a 500).
SERVICE_STATUS: tuple[tuple[type[ServiceError], int], ...] = (
    (errors.BadInputError, 422),
    (errors.NotFoundError, 404),
    (errors.ConflictError, 409),
    (errors.BusyError, 503),
    (ServiceError, 500),
)
# A full worker queue drains in seconds (an assessment takes a few): when to ask again.
RETRY_AFTER_S = 5


class ProblemError(Exception):
    """Raise to answer ``status`` with ``detail``; ``extra`` adds members (e.g. ``errors``)."""

    def __init__(
        self,
        status: int,
        detail: str,
        *,
        headers: dict[str, str] | None = None,
        **extra: Any,
    ) -> None:
        super().__init__(detail)
        self.status, self.detail, self.headers, self.extra = status, detail, headers, extra


def problem_response(
    status: int,
    detail: str,
    *,
    instance: str | None = None,
    headers: dict[str, str] | None = None,
    **extra: Any,
) -> JSONResponse:
    body: dict[str, Any] = {
        "type": "about:blank",
        "title": HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
    }
    if instance is not None:
        body["instance"] = instance
    body.update(extra)
    return JSONResponse(body, status_code=status, headers=headers, media_type=PROBLEM_JSON)


def _validation_errors(error: RequestValidationError) -> list[dict[str, Any]]:
    return [
        {"location": ".".join(str(part) for part in item["loc"]), "message": item["msg"]}
        for item in error.errors()
    ]


def install_problem_handlers(app: FastAPI) -> None:
    async def on_problem(request: Request, error: ProblemError) -> JSONResponse:
        return problem_response(
            error.status,
            error.detail,
            instance=request.url.path,
            headers=error.headers,
            **error.extra,
        )

    async def on_http(request: Request, error: StarletteHTTPException) -> JSONResponse:
        return problem_response(
            error.status_code,
            str(error.detail),
            instance=request.url.path,
            headers=getattr(error, "headers", None),
        )

    async def on_validation(request: Request, error: RequestValidationError) -> JSONResponse:
        errors = _validation_errors(error)
        detail = "; ".join(f"{e['location']}: {e['message']}" for e in errors)
        return problem_response(422, detail, instance=request.url.path, errors=errors)

    async def on_not_found(request: Request, error: NotFoundError) -> JSONResponse:
        return problem_response(404, str(error), instance=request.url.path)

    async def on_service(request: Request, error: ServiceError) -> JSONResponse:
        status = next(code for kind, code in SERVICE_STATUS if isinstance(error, kind))
        headers = {"Retry-After": str(RETRY_AFTER_S)} if status == 503 else None
        return problem_response(status, str(error), instance=request.url.path, headers=headers)

    async def on_unexpected(request: Request, error: Exception) -> JSONResponse:
        log.error("unexpected error on %s %s", request.method, request.url.path, exc_info=error)
        return problem_response(500, "internal error; the service log has the details")

    app.add_exception_handler(ProblemError, on_problem)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, on_http)  # type: ignore[arg-type]
    app.add_exception_handler(RequestValidationError, on_validation)  # type: ignore[arg-type]
    app.add_exception_handler(NotFoundError, on_not_found)  # type: ignore[arg-type]
    app.add_exception_handler(ServiceError, on_service)  # type: ignore[arg-type]
    app.add_exception_handler(Exception, on_unexpected)

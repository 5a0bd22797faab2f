"""ASGI middleware: the request body limit (413) and the audit log of writes.

Both are plain ASGI (not ``BaseHTTPMiddleware``) so the event stream passes through untouched.
"""

from __future__ import annotations

import json
from typing import Any

import anyio
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from prreach_gcs.api.problems import problem_response
from prreach_gcs.store import Store
from prreach_gcs.store.access import record_audit

__all__ = ["AuditLog", "BodyLimit"]

READ_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


class _BodyTooLargeError(Exception):
    pass


class BodyLimit:
    """Answer 413 to a body over ``max_bytes``, whether it declares its length or streams."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await self._refuse(scope, receive, send)
            return
        received = 0
        started = False

        async def counted() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    raise _BodyTooLargeError
            return message

        async def watched(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, counted, watched)
        except _BodyTooLargeError:
            if started:
                raise
            await self._refuse(scope, receive, send)

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = problem_response(
            413, f"request body over the limit of {self.max_bytes} bytes", instance=scope["path"]
        )
        await response(scope, receive, send)


class AuditLog:
    """Record every write under ``prefix`` (who, when, what and the answer) in the store.

    The caller is whoever the auth dependency put in ``request.state.caller`` (``None`` when
    refused before that), and a route may add ``request.state.audit`` details.
    """

    def __init__(self, app: ASGIApp, store: Store, prefix: str) -> None:
        self.app, self.store, self.prefix = app, store, prefix

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            scope["type"] != "http"
            or scope["method"] in READ_METHODS
            or not scope["path"].startswith(self.prefix)
        ):
            await self.app(scope, receive, send)
            return
        recorded = False

        async def watched(message: Message) -> None:
            nonlocal recorded
            if message["type"] == "http.response.start" and not recorded:
                recorded = True  # before the caller hears the answer: the record leads
                await anyio.to_thread.run_sync(self._record, scope, message["status"])
            await send(message)

        try:
            await self.app(scope, receive, watched)
        finally:
            if not recorded:  # the app raised before answering (the caller gets a 500)
                await anyio.to_thread.run_sync(self._record, scope, 500)

    def _record(self, scope: Scope, status: int) -> None:
        state: dict[str, Any] = scope.get("state", {})
        caller = state.get("caller")
        details = dict(state.get("audit", {}))
        if scope.get("query_string"):
            details["query"] = scope["query_string"].decode("latin-1")
        record_audit(
            self.store,
            token=None if caller is None else caller.token,
            action=f"{scope['method']} {scope['path']}",
            status_code=status,
            details=json.loads(json.dumps(details, default=str)),
        )

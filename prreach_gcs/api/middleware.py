"""ASGI middleware: the request body limit (413), the audit log of writes, and giving way to
hazard responses.

Both are plain ASGI (not ``BaseHTTPMiddleware``) so the event stream passes through untouched.
"""

from __future__ import annotations

import asyncio
import json
from typing import Any

import anyio
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from prreach_gcs.api.problems import problem_response
from prreach_gcs.service.fleet import Fleet
from prreach_gcs.store import Store
from prreach_gcs.store.access import record_audit

__all__ = ["AuditLog", "BodyLimit", "GiveWay"]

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


class GiveWay:
    """Hold each new request while ``fleet`` has a hazard response under way, for at most
    ``max_wait_s``: the response's link threads then have the GIL and the cores to
    themselves (the requests already started finish; on the event loop, that is one).

    One task looks every ``poll_s`` for every request waiting, so waiting costs nothing."""

    def __init__(self, app: ASGIApp, fleet: Fleet, max_wait_s: float, poll_s: float = 0.002):
        self.app, self.fleet, self.max_wait_s, self.poll_s = app, fleet, max_wait_s, poll_s
        self._over: asyncio.Task[None] | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and self.fleet.responding():
            if self._over is None or self._over.done():
                self._over = asyncio.ensure_future(self._responses_over())
            with anyio.move_on_after(self.max_wait_s):
                await asyncio.shield(self._over)
        await self.app(scope, receive, send)

    async def _responses_over(self) -> None:
        while self.fleet.responding():
            await asyncio.sleep(self.poll_s)

"""Uvicorn in a thread of the service process, beside the MAVLink links."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Sequence

import anyio.to_thread
import uvicorn
from fastapi import FastAPI

from prreach_gcs.api.app import create_app
from prreach_gcs.api.settings import ApiSettings
from prreach_gcs.api.web import WEB_DIR
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.service.batches import Batches
from prreach_gcs.service.fleet import GroundFleet
from prreach_gcs.service.jobs import AssessmentQueue
from prreach_gcs.service.lease import LeaseKeeper
from prreach_gcs.service.recovery import SubmissionRecovery
from prreach_gcs.service.server import GroundService
from prreach_gcs.store import Store

__all__ = ["DEFAULT_HTTP", "ApiServer", "parse_address", "service_api"]

DEFAULT_HTTP = "127.0.0.1:8000"
# The API loop's worker threads (sync routes, to_thread calls); anyio's default is 40.  Their
# work is short database reads under one GIL on a few cores: past a handful of threads, 32
# concurrent requests only thrash the GIL and overflow the connection pool (5 + 10), each
# overflow a new connection; the rest wait on the loop, where waiting costs nothing.  Two, not
# four: each runnable API thread is one more waiter for the GIL that a link thread of a hazard
# response must win ~100 times per upload (wind response under 32 API clients, median over
# without: 1.7-1.8 with four threads, 1.3-1.5 with one or two; reads per second unchanged).
WORKER_THREADS = 2
# asyncio's own loop, not uvloop: with work on the loop, uvloop served 32 clients unevenly (a
# raw ASGI app busy 1 ms per request, wrk -c32: p50 33 / p99 247 ms under uvloop against
# 33 / 35 ms under asyncio, at the same 950 requests per second).
LOOP = "asyncio"


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:8000`` for IPv6) as ``(host, port)``; port 0 picks a free one."""
    host, _, port = text.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or int(port) > 65535:
        raise ValueError(f"HTTP address {text!r}: expected HOST:PORT, e.g. {DEFAULT_HTTP}")
    return host, int(port)


class ApiServer:
    """Serve ``app`` on ``host:port`` from a daemon thread; :meth:`stop` ends it."""

    def __init__(
        self,
        app: FastAPI,
        host: str,
        port: int,
        *,
        access_log: bool = False,
        on_start: Sequence[Callable[[], object]] = (),
        on_stop: Sequence[Callable[[], None]] = (),
    ) -> None:
        config = uvicorn.Config(
            app,
            host=host,
            port=port,
            log_level="info",
            access_log=access_log,
            lifespan="off",
            log_config=None,  # the process owns logging (serve sets it up; tests capture it)
            timeout_graceful_shutdown=2,
            loop=LOOP,
            # No proxy stands in front (docker-compose publishes the port itself), and
            # nothing reads a client's address: trusting X-Forwarded-* would buy nothing.
            proxy_headers=False,
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._run, name="http", daemon=True)
        self.host, self._on_start, self._on_stop = host, on_start, on_stop

    def _run(self) -> None:
        # uvicorn.Server.run, with the loop's thread limiter set before the first request.
        with asyncio.Runner(loop_factory=self._server.config.get_loop_factory()) as runner:
            runner.run(self._serve())

    async def _serve(self) -> None:
        anyio.to_thread.current_default_thread_limiter().total_tokens = WORKER_THREADS
        await self._server.serve()

    def start(self, timeout_s: float = 15.0) -> ApiServer:
        for begin in self._on_start:
            begin()
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise OSError(f"the HTTP server did not start on {self.host}")
            time.sleep(0.01)
        return self

    @property
    def port(self) -> int:
        """The bound port (the free one chosen when asked for port 0)."""
        return int(self._server.servers[0].sockets[0].getsockname()[1])

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def stop(self) -> None:
        self._server.should_exit = True
        if self._thread.ident is not None:  # started (a failed start is stopped too)
            self._thread.join(timeout=10.0)
        for close in self._on_stop:
            close()


def service_api(
    address: str,
    store: Store,
    service: GroundService | None,
    *,
    batches: Callable[[str], Batches] | None = None,
) -> ApiServer:
    """The API of ``serve``: over ``store``, with ``service``'s vehicles live when it runs and
    ``batches(replica)`` running submitted batches (``None``: they answer 503); both stop
    with it.  Submissions and batches a dead replica left are run again (see
    service.recovery)."""
    host, port = parse_address(address)
    settings = ApiSettings(web_dir=WEB_DIR)
    fleet = None if service is None else GroundFleet(service)
    # The service's lease keeper (started before the API), or one of the API's own.
    leases = LeaseKeeper(store) if service is None else service.leases
    # With a service, its worker pool runs the API's assessments, behind hazard responses.
    pool = None if service is None else service.assessments()
    queue = AssessmentQueue(store, render_png=assessment_png, pool=pool, worker=leases.holder)
    runner = None if batches is None else batches(leases.holder)
    recovery = SubmissionRecovery(queue, leases, batches=runner)
    app = create_app(settings, store=store, fleet=fleet, queue=queue, batches=runner)
    on_start: list[Callable[[], object]] = [recovery.start]
    on_stop = [recovery.stop, queue.close] + ([] if runner is None else [runner.close])
    if service is None:
        on_start.insert(0, leases.start)
        on_stop.append(leases.stop)
    return ApiServer(app, host, port, on_start=on_start, on_stop=on_stop)

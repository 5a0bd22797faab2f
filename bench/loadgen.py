"""HTTP load for the API benchmarks: Debian's ``wrk`` when it is on PATH, else asyncio + httpx.

The Python generator costs a core's worth of CPU per few thousand requests, on the same two
cores as the server: at 32 clients it measured itself more than the server.  ``wrk`` (C,
epoll) costs a few microseconds per request.  Both keep ``clients`` keep-alive connections
busy (a closed loop) until ``requests`` answers or ``seconds`` have passed, whichever first,
and report the same row: ``n``, ``errors``, ``requests_per_s``, ``p50_ms``, ``p99_ms``.
Loopback only: every URL must be on 127.0.0.1.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import numpy as np

__all__ = ["GENERATOR", "background_load", "drive", "warm_up"]

WRK = shutil.which("wrk")
GENERATOR = "wrk" if WRK else "python (asyncio + httpx)"
WRK_THREADS = 2  # one per core of the benchmark machine

# Each wrk thread stops after its share of the requests and says so on stderr; the caller
# interrupts wrk when all have (SIGINT ends its timed sleep, so its duration is the real one).
# Paths are driven round robin; ``done`` prints one JSON line (latencies in microseconds).
WRK_LUA = """
wrk.headers["Authorization"] = "Bearer {token}"
local paths = {{{paths}}}
local limit, count, n = {limit}, 0, 0
function request()
  n = n + 1
  return wrk.format(nil, paths[n % #paths + 1])
end
function response(status, headers, body)
  count = count + 1
  if limit > 0 and count == limit then
    io.stderr:write("limit\\n")
    wrk.thread:stop()
  end
end
function done(summary, latency, requests)
  local e = summary.errors
  io.write(string.format(
    '{{"requests": %d, "duration_us": %d, "errors": %d, "p50_us": %d, "p99_us": %d}}\\n',
    summary.requests, summary.duration, e.connect + e.read + e.write + e.status + e.timeout,
    latency:percentile(50), latency:percentile(99)))
end
"""


def _loopback(urls: list[str]) -> str:
    """The ``http://127.0.0.1:PORT`` all ``urls`` share (anything else is refused)."""
    origins = {f"{u.scheme}://{u.netloc}" for u in map(urlsplit, urls)}
    if len(origins) != 1 or urlsplit(urls[0]).hostname != "127.0.0.1":
        raise ValueError(f"load goes to one server on 127.0.0.1 only, not {sorted(origins)}")
    return origins.pop()


@contextlib.contextmanager
def _wrk(
    urls: list[str], token: str | None, clients: int, limit: int, seconds: float
) -> Iterator[subprocess.Popen[str]]:
    """``wrk`` driving ``urls`` (``limit`` requests per thread, 0: no limit), its script in
    a private temporary file (the token is not on its command line)."""
    origin = _loopback(urls)
    paths = ", ".join(json.dumps(u[len(origin) :] or "/") for u in urls)
    threads = min(WRK_THREADS, clients)
    script = WRK_LUA.format(token=token or "", paths=paths, limit=limit)
    if token is None:
        script = script.split("\n", 2)[2]  # no Authorization header
    with tempfile.TemporaryDirectory() as tmp:
        lua = Path(tmp) / "load.lua"
        lua.write_text(script, encoding="utf-8")
        command = [WRK or "wrk", f"-t{threads}", f"-c{clients}", f"-d{max(1, round(seconds))}s",
                   "--timeout", "30s", "-s", str(lua), origin]  # fmt: skip
        with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) as process:  # fmt: skip
            try:
                yield process
            finally:
                if process.poll() is None:
                    process.send_signal(signal.SIGINT)
                    process.wait(30)


def _drive_wrk(url: str, token: str | None, clients: int, requests: int, seconds: float) -> dict:
    threads = min(WRK_THREADS, clients)
    with _wrk([url], token, clients, max(1, requests // threads), seconds) as process:
        assert process.stderr is not None and process.stdout is not None
        for stopped, _ in enumerate(iter(process.stderr.readline, ""), start=1):
            if stopped == threads:
                break
        process.send_signal(signal.SIGINT)
        out = process.stdout.read()
    line = out.strip().splitlines()[-1] if out.strip() else ""
    if not line.startswith("{"):
        raise RuntimeError(f"wrk printed no summary: {out!r}")
    summary = json.loads(line)
    return {
        "clients": clients,
        "n": summary["requests"],
        "errors": summary["errors"],
        "requests_per_s": summary["requests"] / (summary["duration_us"] * 1e-6),
        "p50_ms": summary["p50_us"] * 1e-3,
        "p99_ms": summary["p99_us"] * 1e-3,
    }


async def _drive_python(
    url: str, token: str | None, clients: int, requests: int, seconds: float
) -> dict:
    headers = {} if token is None else {"Authorization": f"Bearer {token}"}
    latencies: list[float] = []
    errors = 0
    deadline = time.monotonic() + seconds
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(headers=headers, limits=limits, timeout=30) as client:
        remaining = requests

        async def worker() -> None:
            nonlocal remaining, errors
            while remaining > 0 and time.monotonic() < deadline:
                remaining -= 1
                started = time.perf_counter()
                try:
                    response = await client.get(url)
                except httpx.TransportError:  # a dropped connection counts, and is retried
                    errors += 1
                    continue
                latencies.append(time.perf_counter() - started)
                errors += response.status_code != 200

        started = time.perf_counter()
        await asyncio.gather(*(worker() for _ in range(clients)))
        wall_s = time.perf_counter() - started
    ms = np.asarray(latencies) * 1e3
    return {
        "clients": clients,
        "n": len(latencies),
        "errors": errors,
        "requests_per_s": len(latencies) / wall_s,
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
    }


def warm_up(url: str, token: str | None, clients: int, seconds: float) -> None:
    """``seconds`` of the load :func:`drive` would make, not measured: connections opened, the
    route's statements compiled and its caches filled."""
    _loopback([url])
    headers = {} if token is None else {"Authorization": f"Bearer {token}"}
    httpx.get(url, headers=headers, timeout=30)  # the route answers
    if seconds > 0:
        _drive(url, token, clients, 10**9, seconds)


def drive(url: str, token: str | None, clients: int, requests: int, seconds: float) -> dict:
    """About ``requests`` GETs of ``url`` by ``clients`` concurrent keep-alive clients (or
    until ``seconds`` have passed), after one warm-up request: latencies and throughput."""
    warm_up(url, token, clients, 0.0)
    return _drive(url, token, clients, requests, seconds)


def _drive(url: str, token: str | None, clients: int, requests: int, seconds: float) -> dict:
    if WRK:
        return _drive_wrk(url, token, clients, requests, seconds)
    return asyncio.run(_drive_python(url, token, clients, requests, seconds))


@contextlib.contextmanager
def background_load(urls: list[str], token: str, clients: int) -> Iterator[None]:
    """``clients`` clients driving ``urls`` round robin for as long as the block runs."""
    if WRK:
        with _wrk(urls, token, clients, limit=0, seconds=3600):
            yield
        return
    load = subprocess.Popen([sys.executable, __file__, token, str(clients), *urls])
    try:
        yield
    finally:
        load.terminate()
        load.wait(30)


def _python_background(token: str, clients: int, urls: list[str]) -> None:
    """The fallback's load process: round robin over ``urls`` until terminated."""

    async def run() -> None:
        headers = {"Authorization": f"Bearer {token}"}
        async with httpx.AsyncClient(headers=headers, timeout=30) as client:

            async def worker(offset: int) -> None:
                n = offset
                while True:
                    with contextlib.suppress(httpx.TransportError):
                        await client.get(urls[n % len(urls)])
                    n += 1

            await asyncio.gather(*(worker(i) for i in range(clients)))

    asyncio.run(run())


if __name__ == "__main__":
    _python_background(sys.argv[1], int(sys.argv[2]), sys.argv[3:])

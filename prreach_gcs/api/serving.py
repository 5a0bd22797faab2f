"""The ``serve`` process composed: store, vehicle links and their worker pool, the REST API
with its submission recovery, the event lines on standard output, and the stop.

``prreach-gcs serve`` parses its arguments into :class:`ServeOptions` and calls
:func:`run_serve`; only the batch backend (Dask, loaded by the command) is handed in, since the
API layer stands beside the batch layer, not on it.
"""

from __future__ import annotations

import functools
import gc
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from prreach_gcs.api.deps import Batches
from prreach_gcs.api.server import DEFAULT_HTTP, ApiServer, service_api
from prreach_gcs.api.web import WEB_DIR, dashboard_ready
from prreach_gcs.domain import HazardModelName
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.registry import load_map
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.report.events import format_event
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import (
    DEFAULT_URL,
    SWITCH_INTERVAL_S,
    GroundService,
    ServiceOptions,
    signing_keys,
)
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import DEFAULT_URL as DEFAULT_DB
from prreach_gcs.store import Event, Store, create_store

__all__ = ["DEFAULTS", "MAX_WORKERS", "ServeOptions", "run_serve"]

DEFAULTS = ServiceConfig()
STOP_GRACE_S = 3.0
# Worker processes of one replica: each holds the maps and a solve's memory; more replicas,
# not more workers, is how a deployment grows past a machine's cores.
MAX_WORKERS = 32


@dataclass(frozen=True)
class ServeOptions:
    """What ``prreach-gcs serve`` was asked for (see its ``--help``)."""

    urls: tuple[str, ...] = (DEFAULT_URL,)  # ("none",): the API with no vehicle link
    http: str = DEFAULT_HTTP  # "none": no API
    db: str = DEFAULT_DB
    map_name: str = "default"
    threshold: float = DEFAULTS.assessment.threshold
    hazard_model: HazardModelName = DEFAULTS.assessment.hazard_model
    wind_threshold_m_s: float = DEFAULTS.hazards.wind_threshold_m_s
    deadline_s: float = DEFAULTS.response_deadline_s
    signing_keys: tuple[str, ...] = ()  # FILE or URL=FILE
    service: ServiceOptions = field(default_factory=ServiceOptions)  # id, pool, vehicles, ...
    duration_s: float | None = None


@dataclass
class _Process:
    store: Store
    events: queue.SimpleQueue[Event]
    service: GroundService | None
    http: ApiServer | None


def run_serve(
    options: ServeOptions, *, batches: Callable[[Store, str], Batches] | None = None
) -> int:
    """Serve until SIGINT / SIGTERM or ``options.duration_s``; 0, or 2 after a one-line error
    when the options cannot be served.  ``batches(store, replica)``: the API's batch runner."""
    try:
        process = _compose(options, batches)
    except (MapDataError, ValueError, OSError) as error:
        print(f"prreach-gcs serve: error: {error}", file=sys.stderr)
        return 2
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # see prreach_gcs.service.server
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    if process.service is not None:
        process.service.start()
    http = process.http
    try:
        if http is not None:
            http.start()
            print(f"REST API on {http.url}/api/v1 (docs {http.url}/api/v1/docs)", flush=True)
            if dashboard_ready(WEB_DIR):
                print(f"dashboard on {http.url}/", flush=True)
        # Everything made at start (modules, maps, the app) never becomes garbage: out of the
        # collector's sight, a full collection scans only what requests and responses made,
        # instead of pausing every thread (links, responses, the API) for a tenth of a second.
        gc.freeze()
        _print_events(process.events, stop, options.duration_s)
    finally:
        if http is not None:
            http.stop()
        _stop_within(process.service, process.store, STOP_GRACE_S)
    return 0


def _compose(options: ServeOptions, batches: Callable[[Store, str], Batches] | None) -> _Process:
    if not 1 <= options.service.workers <= MAX_WORKERS:
        raise ValueError(f"--workers must be 1..{MAX_WORKERS}, got {options.service.workers}")
    hazard_map = load_map(options.map_name)
    config = ServiceConfig(
        assessment=AssessmentConfig(threshold=options.threshold, hazard_model=options.hazard_model),
        hazards=HazardConfig(wind_threshold_m_s=options.wind_threshold_m_s),
        response_deadline_s=options.deadline_s,
    )
    urls = list(options.urls)
    keys = signing_keys(options.signing_keys, urls)
    store = create_store(options.db)
    events: queue.SimpleQueue[Event] = queue.SimpleQueue()
    store.on_event(events.put)  # before the service records any
    service = None
    if urls != ["none"]:
        service = GroundService(
            urls,
            store=store,
            hazard_map=hazard_map,
            config=config,
            options=options.service,
            render_png=assessment_png,
            signing_keys=keys,
        )
    http = None
    if options.http != "none":
        runner = None if batches is None else functools.partial(batches, store)
        http = service_api(options.http, store, service, batches=runner)
    return _Process(store, events, service, http)


def _stop_within(service: GroundService | None, store: Store, grace_s: float) -> None:
    """Stop the service, or leave the process once ``grace_s`` has passed.

    An assessment or solve under way cannot be interrupted and may run for a minute; a
    SIGTERM must not wait for it (systemd and Docker kill after ~10 s anyway).  Every record
    is already committed when written, and an abandoned assessment is redone on the next
    start, so nothing is lost by leaving.
    """
    if service is None:
        store.dispose()
        return
    stopper = threading.Thread(target=service.stop, name="stop", daemon=True)
    stopper.start()
    stopper.join(grace_s)
    if stopper.is_alive():
        print(f"prreach-gcs serve: work still running after {grace_s:g} s abandoned",
              file=sys.stderr, flush=True)  # fmt: skip
        sys.stdout.flush()
        os._exit(0)  # worker threads would otherwise be joined at exit
    store.dispose()


def _print_events(
    events: queue.SimpleQueue[Event], stop: threading.Event, duration_s: float | None
) -> None:
    """Print each event this process records, until ``stop`` is set (or ``duration_s`` has
    passed).  Only this replica's own: replicas sharing a database each print theirs, not
    every event in it (a replica writes the events of the vehicles on its links)."""
    deadline = None if duration_s is None else time.monotonic() + duration_s
    while True:
        stopped = stop.wait(0.25) or (deadline is not None and time.monotonic() >= deadline)
        while not events.empty():
            print(format_event(events.get()), flush=True)
        if stopped:
            return

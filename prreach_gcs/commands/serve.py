"""``prreach-gcs serve``: the ground risk service on one or more MAVLink links.

Assesses each vehicle's mission on connect and on change, answers PX4 arm authorisation,
watches telemetry for hazard causes and uploads verified risk-bounded gains; every event goes
to the database and, one line each, to standard output.  The REST API (``--http``) runs in the
same process; ``--mavlink none`` serves it with no vehicle link.  Stops on SIGINT / SIGTERM or
after ``--duration`` seconds.
"""

from __future__ import annotations

import argparse
import functools
import logging
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Sequence

from prreach_gcs.api.server import DEFAULT_HTTP, ApiServer, service_api
from prreach_gcs.api.web import WEB_DIR, dashboard_ready
from prreach_gcs.link import load_signing_key
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.registry import load_map
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.report.events import format_event
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import DEFAULT_URL, SWITCH_INTERVAL_S, GroundService
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import DEFAULT_URL as DEFAULT_DB
from prreach_gcs.store import Event, Store, create_store

DEFAULTS = ServiceConfig()
STOP_GRACE_S = 3.0


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Link to vehicles (our simulator or a PX4), assess their missions, answer arm "
        "authorisation, detect hazard causes and upload verified risk-bounded gain sets."
    )
    parser.add_argument(
        "--mavlink",
        action="append",
        metavar="URL",
        help=f"udpin:HOST:PORT or udpout:HOST:PORT, repeatable (default {DEFAULT_URL}); "
        "'none' runs the API with no vehicle link",
    )
    parser.add_argument(
        "--http",
        default=DEFAULT_HTTP,
        metavar="HOST:PORT",
        help=f"serve the REST API there (default {DEFAULT_HTTP}); 'none' for no API",
    )
    parser.add_argument(
        "--operator", metavar="ORG", help="assign the vehicles the links discover to ORG"
    )
    parser.add_argument(
        "--db",
        default=DEFAULT_DB,
        help=f"SQLAlchemy URL or SQLite file path (default {DEFAULT_DB})",
    )
    parser.add_argument("--map", default="default", help="hazard map (default: embedded)")
    parser.add_argument(
        "--dask-scheduler",
        metavar="tcp://HOST:PORT",
        help="run API batches there (default: a local cluster, made on the first batch)",
    )
    parser.add_argument(
        "--threshold",
        type=float,
        default=DEFAULTS.assessment.threshold,
        help="risk per flight above which arming is denied",
    )
    parser.add_argument(
        "--wind-threshold",
        type=float,
        default=DEFAULTS.hazards.wind_threshold_m_s,
        help="wind speed (m/s) treated as a hazard cause",
    )
    parser.add_argument(
        "--deadline",
        type=float,
        default=DEFAULTS.response_deadline_s,
        help="seconds an online solve may take before the fallback is uploaded",
    )
    parser.add_argument(
        "--sysid",
        type=int,
        default=245,
        help="our MAVLink system id (set the vehicle's COM_ARM_AUTH_ID to it)",
    )
    parser.add_argument(
        "--signing-key",
        action="append",
        metavar="[URL=]FILE",
        help="MAVLink 2 signing key file (32 raw bytes or 64 hex digits, mode 600) for every "
        "link, or URL=FILE for one; repeatable (see docs/link.md)",
    )
    parser.add_argument(
        "--vehicle",
        type=int,
        action="append",
        metavar="SYSID",
        help="serve this vehicle system id on each link (repeatable, at most 8); default: the "
        "first autopilot each link hears, and no other",
    )
    parser.add_argument("--duration", type=float, default=None, help="stop after SECONDS")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    try:
        hazard_map = load_map(args.map)
        config = ServiceConfig(
            assessment=AssessmentConfig(threshold=args.threshold),
            hazards=HazardConfig(wind_threshold_m_s=args.wind_threshold),
            response_deadline_s=args.deadline,
        )
        urls = args.mavlink or [DEFAULT_URL]
        keys = signing_keys(args.signing_key or [], urls)
        store = create_store(args.db)
        events: queue.SimpleQueue[Event] = queue.SimpleQueue()
        store.on_event(events.put)  # before the service records any
        service = None
        if urls != ["none"]:
            service = GroundService(
                urls,
                store=store,
                hazard_map=hazard_map,
                config=config,
                sysid=args.sysid,
                operator=args.operator,
                render_png=assessment_png,
                signing_keys=keys,
                vehicles=args.vehicle or (),
            )
        http = None if args.http == "none" else _api(args, store, service)
    except (MapDataError, ValueError, OSError) as error:
        print(f"prreach-gcs serve: error: {error}", file=sys.stderr)
        return 2
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # see prreach_gcs.service.server
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    if service is not None:
        service.start()
    try:
        if http is not None:
            http.start()
            print(f"REST API on {http.url}/api/v1 (docs {http.url}/api/v1/docs)", flush=True)
            if dashboard_ready(WEB_DIR):
                print(f"dashboard on {http.url}/", flush=True)
        _print_events(events, stop, args.duration)
    finally:
        if http is not None:
            http.stop()
        _stop_within(service, store, STOP_GRACE_S)
    return 0


def _api(args: argparse.Namespace, store: Store, service: GroundService | None) -> ApiServer:
    # Dask loads only when serve runs (and connects on the first batch).
    from prreach_gcs.batch import connect
    from prreach_gcs.batch.runner import BatchRunner

    batches = functools.partial(BatchRunner, store, functools.partial(connect, args.dask_scheduler))
    return service_api(args.http, store, service, batches=batches)


def signing_keys(specs: Sequence[str], urls: Sequence[str]) -> dict[str, bytes]:
    """``FILE`` keys every link, ``URL=FILE`` one of ``urls`` (later specs win)."""
    keys: dict[str, bytes] = {}
    for spec in specs:
        url, separator, path = spec.partition("=")
        if not separator:
            keys.update(dict.fromkeys(urls, load_signing_key(spec)))
        elif url in urls:
            keys[url] = load_signing_key(path)
        else:
            raise ValueError(f"--signing-key {spec}: {url} is not one of the --mavlink links")
    return keys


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

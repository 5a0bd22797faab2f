"""``prreach-gcs serve``: the ground risk service on one or more MAVLink links.

Assesses each vehicle's mission on connect and on change, answers PX4 arm authorisation,
watches telemetry for hazard causes and uploads verified risk-bounded gains; every event goes
to the database and, one line each, to standard output.  The REST API (``--http``) runs in the
same process; ``--mavlink none`` serves it with no vehicle link.  Stops on SIGINT / SIGTERM or
after ``--duration`` seconds.  The process is composed by :mod:`prreach_gcs.api.serving`; this
command parses its arguments and picks the batch backend.
"""

from __future__ import annotations

import argparse
import functools
import logging

from prreach_gcs.api.deps import Batches
from prreach_gcs.api.server import DEFAULT_HTTP
from prreach_gcs.api.serving import DEFAULTS, MAX_WORKERS, ServeOptions, run_serve
from prreach_gcs.domain import HAZARD_MODELS
from prreach_gcs.service.server import DEFAULT_URL, ServiceOptions
from prreach_gcs.store import DEFAULT_URL as DEFAULT_DB
from prreach_gcs.store import Store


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
        "--hazard-model",
        choices=HAZARD_MODELS,
        default=DEFAULTS.assessment.hazard_model,
        help="what each cause does in the vehicles' assessments and hazard responses (run the "
        "sim with the same; an API submission chooses its own, ?hazard_model=) "
        f"(default {DEFAULTS.assessment.hazard_model}; docs/engine.md)",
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
        default=ServiceOptions.sysid,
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
    parser.add_argument(
        "--workers",
        type=int,
        default=ServiceOptions.workers,
        metavar="N",
        help=f"the service's worker processes for assessments and solves (default "
        f"{ServiceOptions.workers}, at most {MAX_WORKERS}; --mavlink none: the API's one)",
    )
    parser.add_argument("--duration", type=float, default=None, help="stop after SECONDS")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    options = ServeOptions(
        urls=tuple(args.mavlink or [DEFAULT_URL]),
        http=args.http,
        db=args.db,
        map_name=args.map,
        threshold=args.threshold,
        hazard_model=args.hazard_model,
        wind_threshold_m_s=args.wind_threshold,
        deadline_s=args.deadline,
        signing_keys=tuple(args.signing_key or ()),
        service=ServiceOptions(
            sysid=args.sysid,
            workers=args.workers,
            operator=args.operator,
            vehicles=tuple(args.vehicle or ()),
        ),
        duration_s=args.duration,
    )
    return run_serve(options, batches=functools.partial(_dask_batches, args.dask_scheduler))


def _dask_batches(scheduler: str | None, store: Store, replica: str) -> Batches:
    # Dask loads only when serve runs (and connects on the first batch).
    from prreach_gcs.batch import connect
    from prreach_gcs.batch.runner import BatchRunner

    return BatchRunner(store, functools.partial(connect, scheduler), replica)

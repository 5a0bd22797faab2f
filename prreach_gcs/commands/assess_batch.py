"""``prreach-gcs assess-batch``: assess many missions at once on Dask.

One task per mission, on a Dask scheduler (``--scheduler tcp://HOST:PORT``) or on a local
cluster sized to the machine.  Each mission is assessed exactly as ``prreach-gcs assess``
assesses it (same options, same figures); results go to the database and to
``DIR/summary.json``.  A bad mission is recorded as failed and the batch carries on.
Exit code: 0 every mission assessed, 1 some mission failed, 2 the batch could not run.

While it runs the command holds a lease (``replica:<host:pid:random>``, as a ``serve`` replica
does) named by its batch.  Killed, it leaves the batch ``running`` with what it stored; once
the lease has expired (3 s) ``assess-batch --resume BATCH_ID`` (or a ``serve`` on the same
database) takes the batch over and assesses only the missions left.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from prreach_gcs.commands.assess import add_assessment_options, assessment_config, geo_map
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.service.batches import BatchRequest
from prreach_gcs.service.lease import LeaseKeeper
from prreach_gcs.service.recovery import live_replicas, replica_lease_key
from prreach_gcs.store import DEFAULT_URL, AssessmentBatch, BatchStatus, Store, create_store
from prreach_gcs.store.store import NotFoundError

if TYPE_CHECKING:
    from prreach_gcs.batch import MissionSource
    from prreach_gcs.maps.registry import NamedMap
    from prreach_gcs.service.assessment_config import AssessmentConfig

EXIT_DONE, EXIT_SOME_FAILED, EXIT_ERROR = 0, 1, 2


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Assess every mission file given, one Dask task each, exactly as 'prreach-gcs "
        "assess' would; write DIR/summary.json and store the results. Exit code 0 when "
        "every mission was assessed, 1 when some failed, 2 when the batch could not run. "
        "A batch left running by a killed assess-batch is finished with --resume BATCH_ID."
    )
    parser.add_argument("paths", nargs="*", metavar="PATH", help="mission files")
    parser.add_argument("--out", required=True, metavar="DIR", help="where summary.json goes")
    parser.add_argument(
        "--resume",
        type=int,
        metavar="BATCH_ID",
        help="instead of PATHs: finish batch BATCH_ID, left running by an assess-batch that "
        "was killed (refused while that process lives, i.e. within 3 s of its death). Its "
        "missions not yet assessed are assessed with the options the batch was started with "
        "(stored with it; the assessment options given here are not used); those it "
        "finished are kept; DIR/summary.json lists them all. A batch already finished only "
        "has its summary written.",
    )
    parser.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="a running Dask scheduler (default: a local cluster, one worker per core)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes of the local cluster (default: one per core)",
    )
    parser.add_argument(
        "--db",
        default=DEFAULT_URL,
        help=f"SQLAlchemy URL or SQLite file path (default {DEFAULT_URL})",
    )
    add_assessment_options(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.scheduler and args.workers:
        return _error("--workers sizes the local cluster; drop it with --scheduler")
    if bool(args.paths) == (args.resume is not None):
        return _error("give mission files or --resume BATCH_ID (not both)")
    try:  # the options before the database: a bad one leaves no batch behind
        new = None if args.resume is not None else (assessment_config(args), geo_map(args.map))
        store = create_store(args.db)
    except (MapDataError, ValueError, OSError) as error:
        return _error(str(error))
    try:
        return _resume(args, store) if new is None else _new(args, store, *new)
    finally:
        store.dispose()


def _new(args: argparse.Namespace, store: Store, config: AssessmentConfig, named: NamedMap) -> int:
    from prreach_gcs.batch import read_sources

    sources = read_sources(args.paths)
    missions = [(source.file, source.text) for source in sources]
    request = BatchRequest(missions, args.map, config, args.cruise_speed)
    return _run(args, store, request, sources, named)


def _resume(args: argparse.Namespace, store: Store) -> int:
    from prreach_gcs.batch import request_sources, write_summary

    try:
        batch = store.batch(args.resume)
    except NotFoundError:
        return _error(f"no batch {args.resume} in {args.db}")
    if batch.status is not BatchStatus.RUNNING:
        summary = write_summary(batch, Path(args.out))
        print(f"batch {batch.id} was {batch.status.value} already; summary in {summary}")
        return _exit_code(batch)
    if batch.worker is not None and replica_lease_key(batch.worker) in live_replicas(store):
        return _error(f"batch {batch.id} is being run by {batch.worker}, which is alive")
    request = BatchRequest.from_stored(batch)
    try:
        named = geo_map(request.map_name)
    except (MapDataError, OSError) as error:
        return _error(f"batch {batch.id}'s map: {error}")
    return _run(args, store, request, request_sources(request), named, taking_over=batch)


def _run(
    args: argparse.Namespace,
    store: Store,
    request: BatchRequest,
    sources: list[MissionSource],
    named: NamedMap,
    *,
    taking_over: AssessmentBatch | None = None,
) -> int:
    """Run ``request`` (a new batch, or the rest of ``taking_over``) under this process's
    lease, then write the batch's summary."""
    # Dask loads only when the command runs.
    from prreach_gcs.batch import close_client, connect, run_batch, start_batch, write_summary

    try:
        client = connect(args.scheduler, args.workers)
    except (OSError, TimeoutError, ValueError) as error:
        return _error(f"cannot reach the Dask scheduler {args.scheduler}: {error}")
    # The lease first: from now on nobody takes this batch over while this process lives.
    leases = LeaseKeeper(store)
    leases.watch(replica_lease_key(leases.holder), lambda held: None)
    leases.start()
    bar = tqdm(total=len(sources), unit="mission", file=sys.stderr, disable=None)
    try:
        if taking_over is None:
            batch_id = start_batch(store, request, leases.holder).id
        elif store.claim_batch(taking_over.id, was=taking_over.worker, worker=leases.holder):
            batch_id = taking_over.id
        else:
            return _error(f"batch {taking_over.id} was taken over by another process")
        report = run_batch(
            sources,
            client=client,
            named=named,
            config=request.config,
            store=store,
            cruise_speed_m_s=request.cruise_speed_m_s,
            batch_id=batch_id,
            operator=request.operator,
            progress=lambda outcome: bar.update(1),
        )
    finally:
        bar.close()
        close_client(client)
        leases.stop()
    for outcome in report.failed:
        print(f"failed: {outcome.error}", file=sys.stderr)
    batch = store.batch(batch_id)
    summary = write_summary(batch, Path(args.out))
    done = sum(item.error is None for item in batch.items)
    print(
        f"batch {batch_id}: {done} assessed, {len(batch.items) - done} failed; summary in {summary}"
    )
    return _exit_code(batch)


def _exit_code(batch: AssessmentBatch) -> int:
    return EXIT_SOME_FAILED if any(item.error for item in batch.items) else EXIT_DONE


def _error(message: str) -> int:
    print(f"prreach-gcs assess-batch: error: {message}", file=sys.stderr)
    return EXIT_ERROR

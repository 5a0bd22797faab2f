"""Run a batch: scatter the map, one Dask task per mission, store each outcome as it comes.

The driver (this process) records the batch with one queued
:class:`~prreach_gcs.store.BatchItem` per mission, broadcasts the hazard map to the workers
once, submits one task per readable mission and stores each outcome as it arrives: the
assessment and its gain sets through :func:`prreach_gcs.service.records.save_assessment` (as
``prreach-gcs assess --db`` does) and the item's verdict, risk or error.  A worker announces
each task it starts on a Dask event topic; the driver marks those items running.  Only the
driver talks to the database, so workers need neither credentials nor the files.
"""

from __future__ import annotations

import json
import os
import queue
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from dask.distributed import Client, Future, LocalCluster, wait

from prreach_gcs.batch.tasks import (
    STARTED_TOPIC,
    MissionOutcome,
    announced,
    file_sha256,
    naming,
)
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.mission import MissionError, file_format, read_text
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.batches import UNFINISHED, BatchRequest
from prreach_gcs.service.records import save_assessment
from prreach_gcs.store import AssessmentBatch, BatchStatus, Store

__all__ = [
    "SUMMARY_NAME",
    "BatchReport",
    "MissionSource",
    "close_client",
    "connect",
    "local_client",
    "read_sources",
    "request_sources",
    "run_batch",
    "start_batch",
    "write_summary",
]

SUMMARY_NAME = "summary.json"
POLL_S = 0.5  # how often the driver records which missions the workers have started
NOT_KEPT = "its text was not kept, so it cannot be run again"


@dataclass(frozen=True)
class MissionSource:
    """A mission file's name and text, or why it could not be read."""

    file: str
    text: str | None
    error: str | None = None


@dataclass(frozen=True)
class BatchReport:
    batch_id: int
    outcomes: list[MissionOutcome]  # in the order the missions were given

    @property
    def failed(self) -> list[MissionOutcome]:
        return [outcome for outcome in self.outcomes if outcome.error is not None]


def read_sources(paths: Sequence[str]) -> list[MissionSource]:
    """The files' texts; an unreadable file becomes a source with its error."""
    sources = []
    for path in paths:
        try:
            sources.append(MissionSource(path, read_text(Path(path))))
        except (MissionError, OSError) as error:
            sources.append(MissionSource(path, None, naming(path, error)))
    return sources


def local_client(workers: int | None = None, *, processes: bool = True) -> Client:
    """A client of a new local cluster: ``workers`` processes (default one per core) of one
    thread each, as assessments are CPU-bound numpy that gains little from threads
    (``processes=False``: threads of this process, for tests)."""
    cluster = LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=processes,
        dashboard_address=None,
    )
    return Client(cluster)


def connect(scheduler: str | None, workers: int | None = None) -> Client:
    """A client of the Dask scheduler at ``scheduler``, or (``None``) of a new local cluster
    of ``workers`` processes."""
    if scheduler is None:
        return local_client(workers)
    return Client(scheduler, timeout="10s")


def close_client(client: Client) -> None:
    """Close ``client``, and its cluster when it is a local one of ours (a scheduler's
    cluster is not ours to stop)."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


def run_batch(
    sources: Sequence[MissionSource],
    *,
    client: Client,
    named: NamedMap,
    config: AssessmentConfig,
    store: Store,
    cruise_speed_m_s: float,
    batch_id: int | None = None,
    operator: str | None = None,
    progress: Callable[[MissionOutcome], None] | None = None,
) -> BatchReport:
    """Assess every mission of ``sources`` on ``client``'s cluster into batch ``batch_id``
    (from :func:`start_batch`; a new one when ``None``), whose unfinished items they are, in
    order; ``progress`` is called once per finished mission.  The assessments are stored on
    behalf of ``operator`` (an organisation, or nobody)."""
    if batch_id is None:
        missions = [(source.file, source.text) for source in sources]
        request = BatchRequest(missions, named.name, config, cruise_speed_m_s, operator)
        batch_id = start_batch(store, request).id
    # The batch's unfinished items are the sources' (all of them, unless it was taken over).
    item_ids = [item.id for item in store.batch(batch_id).items if item.status in UNFINISHED]
    if len(item_ids) != len(sources):
        given = len(sources)
        raise ValueError(f"batch {batch_id}: {len(item_ids)} unfinished items, {given} given")
    outcomes: dict[int, MissionOutcome] = {}

    def record(index: int, outcome: MissionOutcome) -> None:
        outcomes[index] = outcome
        _store(store, item_ids[index], outcome, sources[index].text, operator)
        if progress is not None:
            progress(outcome)

    started: queue.SimpleQueue[int] = queue.SimpleQueue()  # item ids, from the workers
    topic = f"{STARTED_TOPIC}-{batch_id}-{uuid.uuid4().hex[:8]}"
    client.subscribe_topic(topic, lambda event: started.put(event[1]))
    try:
        named_on_workers = client.scatter(named, broadcast=True)
        futures = {}
        for index, source in enumerate(sources):
            if source.text is None:
                record(index, MissionOutcome(source.file, None, error=source.error))
                continue
            key = f"assess-{batch_id}-{index}-{file_sha256(source.text)[:12]}"
            future = client.submit(announced, topic, item_ids[index], source.file,
                                   source.text, named_on_workers, config, cruise_speed_m_s,
                                   key=key, pure=False)  # fmt: skip
            futures[future] = index
        pending = set(futures)
        while pending:
            done, pending = _wait_some(pending)
            _mark_started(store, started)
            for future in done:
                record(futures[future], _outcome(future, sources[futures[future]]))
    except BaseException as error:
        store.finish_batch(batch_id, BatchStatus.FAILED, error=f"the batch stopped: {error!r}")
        raise
    finally:
        client.unsubscribe_topic(topic)
    store.finish_batch(batch_id, BatchStatus.DONE)
    return BatchReport(batch_id, [outcomes[i] for i in range(len(sources))])


def start_batch(store: Store, request: BatchRequest, worker: str | None = None) -> AssessmentBatch:
    """Record batch ``request`` of replica ``worker`` (``None``: of no replica): one queued
    item per mission, its text kept for a replica that takes the batch over."""
    files = [
        (file, None if text is None else file_sha256(text), text) for file, text in request.missions
    ]
    return store.start_batch(
        files, config=request.stored_config(), operator=request.operator, worker=worker
    )


def _wait_some(pending: set[Future]) -> tuple[set[Future], set[Future]]:
    """The futures that finished within :data:`POLL_S` (maybe none), and the rest."""
    try:
        done, not_done = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
    except TimeoutError:
        return set(), pending
    return set(done), set(not_done)


def _mark_started(store: Store, started: queue.SimpleQueue[int]) -> None:
    item_ids = []
    while not started.empty():
        item_ids.append(started.get())
    if item_ids:
        store.start_batch_items(item_ids)


def request_sources(request: BatchRequest) -> list[MissionSource]:
    """The sources of a stored batch's unfinished missions (:meth:`BatchRequest.from_stored`),
    to run them again."""
    return [
        MissionSource(file, text, None if text is not None else NOT_KEPT)
        for file, text in request.missions
    ]


def write_summary(batch: AssessmentBatch, out_dir: Path) -> Path:
    """``out_dir/summary.json``: one ``{"file", "sha256", "verdict", "risk", "error"}`` per
    mission of the stored ``batch``, in the order given."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / SUMMARY_NAME
    summary = [
        {
            "file": item.file,
            "sha256": item.sha256,
            "verdict": None if item.verdict is None else item.verdict.value,
            "risk": item.risk,
            "error": item.error,
        }
        for item in batch.items
    ]
    path.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    return path


def _outcome(future: Future, source: MissionSource) -> MissionOutcome:
    # assess_text turns bad input into an outcome; anything else (a bug, a worker that died
    # with the task) fails this mission only.
    if future.status == "finished":
        return future.result()
    sha256 = None if source.text is None else file_sha256(source.text)
    return MissionOutcome(source.file, sha256, error=naming(source.file, future.exception()))


def _store(
    store: Store,
    item_id: int,
    outcome: MissionOutcome,
    text: str | None,
    operator: str | None,
) -> None:
    # The assessment and the item's outcome in one transaction: a driver killed between
    # them would leave an assessment no item names, and the item assessed again.
    with store.transaction():
        assessment_id = None
        if outcome.assessment is not None and text is not None:
            saved = save_assessment(
                store,
                outcome.assessment,
                text,
                file_format=file_format(text),
                name=Path(outcome.file).name,
                operator=operator,
            )
            assessment_id = saved.assessment.id
        summary = outcome.summary()
        store.finish_batch_item(
            item_id,
            verdict=summary["verdict"],
            risk=summary["risk"],
            error=outcome.error,
            assessment_id=assessment_id,
        )

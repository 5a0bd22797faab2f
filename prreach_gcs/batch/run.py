"""Run a batch: scatter the map, one Dask task per mission, store each outcome as it comes.

The driver (this process) broadcasts the hazard map to the workers once, submits one task per
readable mission and stores each outcome as it arrives: the assessment and its gain sets
through :func:`prreach_gcs.service.records.save_assessment` (as ``prreach-gcs assess --db``
does), and one :class:`~prreach_gcs.store.BatchItem` per mission, failed ones included.  Only
the driver talks to the database, so workers need neither credentials nor the files.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from dask.distributed import Client, Future, LocalCluster, as_completed

from prreach_gcs.batch.tasks import MissionOutcome, assess_text, file_sha256, naming
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.mission import MissionError, file_format, read_text
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.records import save_assessment
from prreach_gcs.store import BatchStatus, Store

__all__ = [
    "SUMMARY_NAME",
    "BatchReport",
    "MissionSource",
    "local_client",
    "read_sources",
    "run_batch",
    "write_summary",
]

SUMMARY_NAME = "summary.json"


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


def local_client(workers: int | None = None) -> Client:
    """A client of a new local cluster: ``workers`` processes (default one per core) of one
    thread each, as assessments are CPU-bound numpy that gains little from threads."""
    cluster = LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
    )
    return Client(cluster)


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
    (a new one when ``None``); ``progress`` is called once per finished mission.  The
    assessments are stored on behalf of ``operator`` (an organisation, or nobody)."""
    if batch_id is None:
        batch_id = store.start_batch(
            len(sources), config=batch_config(named, config, cruise_speed_m_s), operator=operator
        ).id
    outcomes: dict[int, MissionOutcome] = {}

    def record(index: int, outcome: MissionOutcome) -> None:
        outcomes[index] = outcome
        _store(store, batch_id, outcome, sources[index].text, operator)
        if progress is not None:
            progress(outcome)

    try:
        named_on_workers = client.scatter(named, broadcast=True)
        futures = {}
        for index, source in enumerate(sources):
            if source.text is None:
                record(index, MissionOutcome(source.file, None, error=source.error))
                continue
            key = f"assess-{index}-{file_sha256(source.text)[:12]}"
            future = client.submit(assess_text, source.file, source.text, named_on_workers,
                                   config, cruise_speed_m_s, key=key, pure=False)  # fmt: skip
            futures[future] = index
        for future in as_completed(futures):
            index = futures[future]
            record(index, _outcome(future, sources[index]))
    except BaseException:
        store.finish_batch(batch_id, BatchStatus.FAILED)
        raise
    store.finish_batch(batch_id, BatchStatus.DONE)
    return BatchReport(batch_id, [outcomes[i] for i in range(len(sources))])


def write_summary(report: BatchReport, out_dir: Path) -> Path:
    """``out_dir/summary.json``: one ``{"file", "sha256", "verdict", "risk", "error"}`` per
    mission, in the order given."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / SUMMARY_NAME
    summary = [outcome.summary() for outcome in report.outcomes]
    path.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    return path


def batch_config(
    named: NamedMap, config: AssessmentConfig, cruise_speed_m_s: float
) -> dict[str, object]:
    """What a batch assumed, as stored with it."""
    return {
        "map": named.name,
        "threshold": config.threshold,
        "period_steps_N": config.period_steps,
        "horizon_T": config.horizon,
        "solve_gains": config.solve_gains,
        "cruise_speed_m_s": cruise_speed_m_s,
    }


def _outcome(future: Future, source: MissionSource) -> MissionOutcome:
    # assess_text turns bad input into an outcome; anything else (a bug, a worker that died
    # with the task) fails this mission only.
    if future.status == "finished":
        return future.result()
    sha256 = None if source.text is None else file_sha256(source.text)
    return MissionOutcome(source.file, sha256, error=naming(source.file, future.exception()))


def _store(
    store: Store,
    batch_id: int,
    outcome: MissionOutcome,
    text: str | None,
    operator: str | None,
) -> None:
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
    store.add_batch_item(
        batch_id,
        file=outcome.file,
        sha256=outcome.sha256,
        verdict=summary["verdict"],
        risk=summary["risk"],
        error=outcome.error,
        assessment_id=assessment_id,
    )

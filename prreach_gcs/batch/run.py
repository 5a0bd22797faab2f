"""Run a batch: read the files, scatter the map, one Dask task per mission, collect.

The driver (this process) reads every file, broadcasts the hazard map to the workers once,
submits one task per readable file and stores each outcome as it arrives: the assessment and
its gain sets through :func:`prreach_gcs.service.records.save_assessment` (as
``prreach-gcs assess --db`` does), and one :class:`~prreach_gcs.store.BatchItem` per file,
failed ones included.  Only the driver talks to the database, so workers need no credentials.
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

__all__ = ["SUMMARY_NAME", "BatchReport", "local_client", "run_batch"]

SUMMARY_NAME = "summary.json"


@dataclass(frozen=True)
class BatchReport:
    batch_id: int
    outcomes: list[MissionOutcome]  # in the order the files were given
    summary_path: Path

    @property
    def failed(self) -> list[MissionOutcome]:
        return [outcome for outcome in self.outcomes if outcome.error is not None]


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
    paths: Sequence[str],
    *,
    client: Client,
    named: NamedMap,
    config: AssessmentConfig,
    store: Store,
    out_dir: Path,
    cruise_speed_m_s: float,
    progress: Callable[[MissionOutcome], None] | None = None,
) -> BatchReport:
    """Assess every file of ``paths`` on ``client``'s cluster; ``progress`` is called once per
    finished file.  Writes ``out_dir/summary.json`` and returns the outcomes in input order."""
    out_dir.mkdir(parents=True, exist_ok=True)
    batch = store.start_batch(len(paths), config=_batch_config(named, config, cruise_speed_m_s))
    outcomes: dict[int, MissionOutcome] = {}
    texts: dict[int, str] = {}
    for index, path in enumerate(paths):
        try:
            texts[index] = read_text(Path(path))
        except (MissionError, OSError) as error:
            outcomes[index] = MissionOutcome(path, None, error=naming(path, error))
    try:
        named_on_workers = client.scatter(named, broadcast=True)
        futures = {
            client.submit(
                assess_text, paths[i], text, named_on_workers, config, cruise_speed_m_s,
                key=f"assess-{i}-{file_sha256(text)[:12]}", pure=False,
            ): i
            for i, text in texts.items()
        }  # fmt: skip
        for outcome in outcomes.values():
            _record(store, batch.id, outcome, None, progress)
        for future in as_completed(futures):
            index = futures[future]
            outcome = _outcome(future, paths[index], texts[index])
            outcomes[index] = outcome
            _record(store, batch.id, outcome, texts[index], progress)
    except BaseException:
        store.finish_batch(batch.id, BatchStatus.FAILED)
        raise
    store.finish_batch(batch.id, BatchStatus.DONE)
    ordered = [outcomes[i] for i in range(len(paths))]
    summary_path = out_dir / SUMMARY_NAME
    summary = [outcome.summary() for outcome in ordered]
    summary_path.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    return BatchReport(batch.id, ordered, summary_path)


def _outcome(future: Future, file: str, text: str) -> MissionOutcome:
    # assess_text turns bad input into an outcome; anything else (a bug, a worker that died
    # with the task) fails this mission only.
    if future.status == "finished":
        return future.result()
    return MissionOutcome(file, file_sha256(text), error=naming(file, future.exception()))


def _record(
    store: Store,
    batch_id: int,
    outcome: MissionOutcome,
    text: str | None,
    progress: Callable[[MissionOutcome], None] | None,
) -> None:
    assessment_id = None
    if outcome.assessment is not None and text is not None:
        saved = save_assessment(
            store,
            outcome.assessment,
            text,
            file_format=file_format(text),
            name=Path(outcome.file).name,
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
    if progress is not None:
        progress(outcome)


def _batch_config(
    named: NamedMap, config: AssessmentConfig, cruise_speed_m_s: float
) -> dict[str, object]:
    return {
        "map": named.name,
        "threshold": config.threshold,
        "period_steps_N": config.period_steps,
        "horizon_T": config.horizon,
        "solve_gains": config.solve_gains,
        "cruise_speed_m_s": cruise_speed_m_s,
    }

"""The API's batch runner on a real (in-process) Dask cluster: batches run one after another,
and a batch still waiting when the service stops is failed with a reason, not left
``running`` for ever."""

from __future__ import annotations

from pathlib import Path

from prreach_gcs.batch import local_client
from prreach_gcs.batch.runner import STOPPED, BatchRunner
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.batches import BatchRequest
from prreach_gcs.store import AssessmentStatus, BatchStatus, create_store

HOP = Path(__file__).resolve().parents[2] / "missions" / "center_city_east_short_hop.plan"


def test_a_waiting_batch_fails_when_the_runner_stops(tmp_path):
    store = create_store(f"sqlite:///{tmp_path / 'runner.db'}")
    runner = BatchRunner(store, lambda: local_client(1, processes=False))
    options = dict(map_name="default", config=AssessmentConfig(solve_gains=False),
                   cruise_speed_m_s=5.0, operator="acme")  # fmt: skip
    try:
        first = runner.submit(BatchRequest([("hop.plan", HOP.read_text())], **options))
        second = runner.submit(
            BatchRequest([("hop.plan", HOP.read_text()), ("b.plan", "{")], **options)
        )
        runner.close()  # while the first is under way (its cluster starts first)
        ran, waited = store.batch(first.id), store.batch(second.id)
    finally:
        store.dispose()
    assert ran.status is BatchStatus.DONE
    assert [item.status for item in ran.items] == [AssessmentStatus.DONE]
    assert waited.status is BatchStatus.FAILED and waited.finished_at is not None
    assert [(i.status, i.error) for i in waited.items] == [(AssessmentStatus.FAILED, STOPPED)] * 2

"""The API's batch runner on a real (in-process) Dask cluster: batches run one after another,
and a batch still waiting when the service stops is failed with a reason, not left
``running`` for ever."""

from __future__ import annotations

from pathlib import Path

import pytest

from prreach_gcs.batch import close_client, local_client, read_sources, run_batch
from prreach_gcs.batch.runner import STOPPED, BatchRunner
from prreach_gcs.maps import load_map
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


def test_a_driver_killed_between_an_assessment_and_its_item_stores_neither(store, monkeypatch):
    # Else the assessment would be left behind, named by no item, and the item (still
    # unfinished) assessed again by whoever takes the batch over: a duplicate row.
    def killed(*args, **kwargs):
        raise RuntimeError("killed before the item's outcome")

    monkeypatch.setattr(store, "finish_batch_item", killed)
    client = local_client(1, processes=False)
    try:
        with pytest.raises(RuntimeError, match="killed"):
            run_batch(read_sources([str(HOP)]), client=client, named=load_map("default"),
                      config=AssessmentConfig(solve_gains=False), store=store,
                      cruise_speed_m_s=5.0)  # fmt: skip
    finally:
        close_client(client)
    assert store.assessments() == [] and store.missions() == []

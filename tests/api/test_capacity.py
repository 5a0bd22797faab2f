"""Bounded work through the API: a full worker queue, or too many route suggestions, answers
503 problem+json with ``Retry-After`` and stores nothing (on SQLite and PostgreSQL).

The queue runs on a pool of one thread whose worker is held by a gated job and whose queue
(one place) is taken by another, so every further job is refused.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import func, select

from prreach_gcs.api import ApiSettings, create_app
from prreach_gcs.api.problems import PROBLEM_JSON, RETRY_AFTER_S
from prreach_gcs.api.server import ApiServer
from prreach_gcs.service.jobs import AssessmentQueue, make_request
from prreach_gcs.service.suggestion_jobs import SuggestionJobs
from prreach_gcs.service.workers import Priority, WorkPool, thread_pool
from prreach_gcs.store import Assessment, AssessmentStatus, MissionRecord, Store
from prreach_gcs.store.submissions import queue_assessment
from sim.harness import poll_until
from tests.api.conftest import Api, RecordingFleet, seed

ROOT = Path(__file__).resolve().parents[2]
HOP = (ROOT / "missions" / "independence-mall-hop.waypoints").read_text()


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def full(request, db_opener, tmp_path) -> Iterator[tuple[Api, WorkPool, threading.Event]]:
    """An API whose worker pool is busy and whose queue is full, and the gate that frees it."""
    with db_opener(request.param, tmp_path) as open_store:
        store = open_store()
        pool, gate = thread_pool(1, max_queued=1), threading.Event()
        queue = AssessmentQueue(store, pool=pool.executor(Priority.ASSESSMENT))
        app = create_app(ApiSettings(), store=store, fleet=RecordingFleet(), queue=queue)
        server = ApiServer(app, "127.0.0.1", 0).start()
        try:
            held = [pool.submit(Priority.ASSESSMENT, gate.wait, 30.0) for _ in range(2)]
            assert pool.queued == 1  # one running, one waiting: the queue is full
            yield Api(app, store, server, RecordingFleet(), seed(store)), pool, gate
            gate.set()
            assert all(job.result(timeout=10.0) for job in held)
        finally:
            gate.set()
            server.stop()
            queue.close()
            pool.close()


def _count(store: Store, model: type) -> int:
    with store.read() as session:
        return session.scalar(select(func.count()).select_from(model))


def _assert_busy(response) -> None:
    assert response.status_code == 503, response.text
    assert response.headers["content-type"] == PROBLEM_JSON
    assert response.headers["retry-after"] == str(RETRY_AFTER_S)
    assert "full" in response.json()["detail"] or "under way" in response.json()["detail"]


def test_a_submission_to_a_full_queue_is_503_and_stores_nothing(full):
    api, _, _ = full
    before = _count(api.store, Assessment), _count(api.store, MissionRecord)
    with api.client(api.token("operator", "acme")) as acme:
        refused = acme.post(
            "/api/v1/assessments", content=HOP, headers={"content-type": "text/plain"}
        )
    _assert_busy(refused)
    assert "worker queue is full" in refused.json()["detail"]
    assert (_count(api.store, Assessment), _count(api.store, MissionRecord)) == before
    with api.client(api.token("regulator")) as regulator:
        audit = regulator.get("/api/v1/audit").json()["items"][0]
    assert (audit["action"], audit["status_code"]) == ("POST /api/v1/assessments", 503)


def test_a_suggestion_to_a_full_queue_is_503_and_keeps_no_job(full):
    api, _, _ = full
    path = f"/api/v1/assessments/{api.seeds['acme'].submission}/suggestion"
    with api.client(api.token("operator", "acme")) as acme:
        _assert_busy(acme.post(path, json={"corridor_m": 100}))
        assert acme.get(path).json()["status"] == "none"


def test_suggestions_past_the_bound_are_503(full):
    api, pool, gate = full
    jobs = api.app.state.suggestions = SuggestionJobs(api.store, api.app.state.queue,
                                                      max_active=1)  # fmt: skip
    pool.max_queued = 2  # room in the queue: the bound on searches is what refuses
    first, second = api.seeds["acme"].submission, api.seeds["acme"].assessment
    with api.client(api.token("operator", "acme")) as acme:
        accepted = acme.post(f"/api/v1/assessments/{first}/suggestion", json={})
        assert accepted.status_code == 202, accepted.text
        refused = acme.post(f"/api/v1/assessments/{second}/suggestion", json={})
        _assert_busy(refused)
        assert "1 route suggestions are under way" in refused.json()["detail"]
        assert acme.get(f"/api/v1/assessments/{second}/suggestion").json()["status"] == "none"
    gate.set()  # the search then runs and fails (the seeded mission is no real one)
    job = jobs.job(first)
    assert job is not None
    poll_until(lambda: not job.active, 30.0, "the search to end")
    assert job.status == "failed"


def test_finished_suggestions_past_the_kept_bound_are_forgotten_oldest_first(full):
    api, _, gate = full
    gate.set()
    jobs = SuggestionJobs(api.store, api.app.state.queue, max_kept=1)
    first, second = api.seeds["acme"].submission, api.seeds["acme"].assessment
    done = jobs.submit(first, 100.0, "acme")
    poll_until(lambda: not done.active, 30.0, "the search to end")
    jobs.submit(second, 100.0, "acme")
    assert jobs.job(first) is None and jobs.job(second) is not None


def test_a_taken_over_submission_a_full_queue_refuses_is_failed_not_lost(full):
    api, _, _ = full
    mission = api.store.add_mission(HOP, file_format="wpl", name="hop.waypoints")
    record = queue_assessment(api.store, mission.id, threshold=1e-3, operator="acme")
    request = make_request(HOP, file_format="wpl", name="hop.waypoints", map_name="default")
    api.app.state.queue.resume(record.id, request)
    stored = api.store.assessment(record.id)
    assert stored.status is AssessmentStatus.FAILED and "worker queue is full" in stored.error

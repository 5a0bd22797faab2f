"""Submissions and batches survive a dead replica: a ``prreach-gcs serve`` killed with SIGKILL
(its whole process group, solver and Dask workers included) leaves its submission queued or
running, or its batch running; the next ``serve`` to start on the database runs it again
(SQLite), and on PostgreSQL a replica already running takes over a dead replica's submission
or batch but never a live one's.  A batch taken over runs only the missions left: those the
dead replica finished keep their assessments; a killed ``assess-batch``'s batch is taken over
the same way."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest

from prreach_gcs.service.recovery import RECOVER_S
from prreach_gcs.store import (
    Assessment,
    AssessmentBatch,
    AssessmentStatus,
    BatchStatus,
    Store,
    create_store,
)
from prreach_gcs.store.access import create_token
from sim.harness import die_with_parent, kill_group, poll_until

ROOT = Path(__file__).resolve().parents[2]
MISSION = (ROOT / "missions" / "center_city_east_dense_blocks.plan").read_bytes()
SUBMISSIONS = 20
# Enough missions that a replica cannot finish the batch before it is killed: Dask's local
# cluster (two workers here) starts on the first batch, then a second or so per mission.
BATCH = {
    # Enough that a replica killed after its first result and a recovery sweep (7.5 s) has
    # not finished them all, even on a quiet machine (two workers, about 0.25 s a mission:
    # 40 were all done once).
    "missions": [{"name": f"m{i:02d}.plan", "content": MISSION.decode()} for i in range(80)],
    "solve_gains": False,
}
UNFINISHED = (AssessmentStatus.QUEUED, AssessmentStatus.RUNNING)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Replica:
    """``serve --mavlink none`` in a process group of its own (killed whole, as a host dies)."""

    def __init__(self, url: str, log: Path) -> None:
        self.port = free_port()
        command = [sys.executable, "-m", "prreach_gcs.cli", "serve", "--mavlink", "none",
                   "--http", f"127.0.0.1:{self.port}", "--db", url]  # fmt: skip
        with log.open("wb") as out:
            self.process = subprocess.Popen(
                command, stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                preexec_fn=die_with_parent,  # a test run killed outright leaves no serve
            )  # fmt: skip
        self.log = log
        poll_until(self._up, 120, f"serve on {self.port}", interval_s=0.2)

    def _up(self) -> bool:
        assert self.process.poll() is None, self.log.read_text()
        try:
            return httpx.get(f"http://127.0.0.1:{self.port}/healthz", timeout=2).is_success
        except httpx.HTTPError:
            return False

    def submit(self, token: str) -> int:
        answer = httpx.post(
            f"http://127.0.0.1:{self.port}/api/v1/assessments",
            content=MISSION,
            headers={"Authorization": f"Bearer {token}", "content-type": "application/json"},
            timeout=30,
        )
        assert answer.status_code == 202, answer.text
        return int(answer.json()["id"])

    def submit_batch(self, token: str) -> int:
        answer = httpx.post(
            f"http://127.0.0.1:{self.port}/api/v1/assessment-batches",
            json=BATCH,
            headers={"Authorization": f"Bearer {token}"},
            timeout=60,
        )
        assert answer.status_code == 202, answer.text
        return int(answer.json()["id"])

    def kill(self) -> None:
        os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=10)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill()


def record(store, assessment_id: int) -> Assessment:
    (found,) = [a for a in store.assessments() if a.id == assessment_id]
    return found


def finished(store, assessment_id: int) -> Assessment | None:
    found = record(store, assessment_id)
    return None if found.status in UNFINISHED else found


def started(store, assessment_id: int) -> bool:
    return record(store, assessment_id).status is AssessmentStatus.RUNNING


@dataclass(frozen=True)
class Database:
    """The replicas' database, the test's store on it and an operator's token."""

    url: str
    store: Store
    token: str


@pytest.fixture
def database(request, tmp_path) -> Iterator[Database]:
    """A new PostgreSQL database for a test marked ``postgres``, else SQLite in ``tmp_path``."""
    if request.node.get_closest_marker("postgres"):
        url = request.getfixturevalue("postgres_database")
    else:
        url = f"sqlite:///{tmp_path / 'service.db'}"
    store = create_store(url)
    try:
        _, token = create_token(store, name="ops", role="operator", operator="acme")
        yield Database(url, store, token)
    finally:
        store.dispose()


@dataclass
class Replicas:
    """The test's replicas, each ``serve`` on its database with a log in ``tmp_path``."""

    database: Database
    tmp_path: Path
    running: list[Replica] = field(default_factory=list)

    def start(self, name: str) -> Replica:
        replica = Replica(self.database.url, self.tmp_path / f"{name}.log")
        self.running.append(replica)
        return replica


@pytest.fixture
def replicas(database, tmp_path) -> Iterator[Replicas]:
    started = Replicas(database, tmp_path)
    yield started
    for replica in started.running:
        replica.stop()


def test_a_killed_replicas_submission_runs_at_the_next_start(replicas, database):
    store = database.store
    first = replicas.start("first")
    assessment_id = first.submit(database.token)
    poll_until(lambda: started(store, assessment_id), 120, "the solve to start")
    first.kill()
    left = record(store, assessment_id)
    assert left.status is AssessmentStatus.RUNNING and left.worker  # as the crash left it

    replicas.start("second")
    done = poll_until(lambda: finished(store, assessment_id), 300, "the rerun", interval_s=0.5)
    assert done.status is AssessmentStatus.DONE, done.error
    assert done.risk is not None and done.worker not in (None, left.worker)


@pytest.mark.postgres
@pytest.mark.timeout(900)  # twenty solves after the takeover, on a shared machine
def test_replicas_take_a_dead_ones_submission_and_never_a_live_ones(replicas, database):
    store = database.store
    a = replicas.start("a")
    replicas.start("b")  # looks for dead replicas' work
    # Enough work that A cannot finish it all before it is killed, however fast the
    # machine: one solve at a time, each a few seconds at least.
    submitted = [a.submit(database.token) for _ in range(SUBMISSIONS)]
    owner = record(store, submitted[0]).worker
    poll_until(lambda: started(store, submitted[0]), 120, "A's first solve to start")
    time.sleep(2 * RECOVER_S)  # B has looked (at its start and since): A is alive
    assert {record(store, i).worker for i in submitted} == {owner}
    a.kill()
    left = [i for i in submitted if finished(store, i) is None]
    assert left, "A finished every submission before it was killed"
    for assessment_id in left:
        done = poll_until(lambda i=assessment_id: finished(store, i), 300, "B's rerun",
                          interval_s=0.5)  # fmt: skip
        assert done.status is AssessmentStatus.DONE, done.error
        assert done.worker not in (None, owner)


def some_done(store, batch_id: int) -> bool:
    return any(item.status is AssessmentStatus.DONE for item in store.batch(batch_id).items)


def batch_finished(store, batch_id: int) -> AssessmentBatch | None:
    batch = store.batch(batch_id)
    return None if batch.status is BatchStatus.RUNNING else batch


def left_by_the_kill(store, batch_id: int) -> tuple[AssessmentBatch, dict[int, int | None]]:
    """The batch as the crash left it, and the assessment of each item it finished."""
    left = store.batch(batch_id)
    assert left.status is BatchStatus.RUNNING and left.worker  # as the crash left it
    kept = {i.id: i.assessment_id for i in left.items if i.status is AssessmentStatus.DONE}
    assert 0 < len(kept) < len(left.items), "the batch was not mid-way when killed"
    return left, kept


def assert_taken_over(store, batch_id: int, left: AssessmentBatch, kept: dict[int, int | None]):
    done = poll_until(lambda: batch_finished(store, batch_id), 300, "the batch to finish",
                      interval_s=0.5)  # fmt: skip
    assert done.status is BatchStatus.DONE
    assert done.worker not in (None, left.worker)
    assert [(i.status, i.error) for i in done.items] == [(AssessmentStatus.DONE, None)] * len(
        BATCH["missions"]
    )
    assert all(i.risk is not None and i.assessment_id is not None for i in done.items)
    # What the dead replica finished was not run again.
    assert {i.id: i.assessment_id for i in done.items if i.id in kept} == kept


@pytest.mark.timeout(900)  # two serve starts, a Dask cluster each, on a shared machine
def test_a_killed_replicas_batch_is_finished_at_the_next_start(replicas, database):
    store = database.store
    first = replicas.start("first")
    batch_id = first.submit_batch(database.token)
    poll_until(lambda: some_done(store, batch_id), 180, "the batch's first mission")
    first.kill()
    left, kept = left_by_the_kill(store, batch_id)

    replicas.start("second")
    assert_taken_over(store, batch_id, left, kept)


@pytest.mark.postgres
@pytest.mark.timeout(900)
def test_replicas_take_a_dead_ones_batch_and_never_a_live_ones(replicas, database):
    store = database.store
    a = replicas.start("a")
    replicas.start("b")  # looks for dead replicas' work
    batch_id = a.submit_batch(database.token)
    submitted_at = time.monotonic()
    owner = store.batch(batch_id).worker
    poll_until(lambda: some_done(store, batch_id), 180, "A's first mission")
    # B sweeps every RECOVER_S: it has looked at the batch while A was alive.
    time.sleep(max(0.0, submitted_at + 1.5 * RECOVER_S - time.monotonic()))
    assert store.batch(batch_id).worker == owner
    a.kill()
    left, kept = left_by_the_kill(store, batch_id)
    assert left.worker == owner
    assert_taken_over(store, batch_id, left, kept)


@pytest.mark.timeout(900)
def test_a_killed_assess_batchs_batch_is_finished_by_the_next_serve(replicas, database, tmp_path):
    store = database.store
    files = []
    for mission in BATCH["missions"]:
        files.append(tmp_path / mission["name"])
        files[-1].write_text(mission["content"], encoding="utf-8")
    options = ["--out", str(tmp_path / "out"), "--db", database.url, "--workers", "2", "--no-gains"]
    command = [sys.executable, "-m", "prreach_gcs.cli", "assess-batch", *map(str, files), *options]
    with (tmp_path / "assess-batch.log").open("wb") as out:
        driver = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                  start_new_session=True, preexec_fn=die_with_parent)  # fmt: skip
    try:
        (batch,) = poll_until(store.running_batches, 180, "the batch", interval_s=0.2)
        poll_until(lambda: some_done(store, batch.id), 180, "the batch's first mission")
        kill_group(driver)
        left, kept = left_by_the_kill(store, batch.id)

        replicas.start("serve")
        assert_taken_over(store, batch.id, left, kept)
    finally:
        kill_group(driver)

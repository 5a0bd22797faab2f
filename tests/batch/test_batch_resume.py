"""A killed ``prreach-gcs assess-batch`` loses nothing: kill -9 of its process group mid-batch
leaves the batch ``running`` under the lease of the dead process; ``assess-batch --resume``
is refused while that process lives, then assesses only the missions left, with the options
the batch was started with, keeps what the dead process stored and writes the whole summary."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from prreach_gcs.cli import main
from prreach_gcs.service.recovery import live_replicas, replica_lease_key
from prreach_gcs.store import AssessmentBatch, AssessmentStatus, BatchStatus, create_store
from sim.harness import die_with_parent, kill_group, poll_until

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "center_city_east_dense_blocks.plan"
MISSIONS = 60  # about 0.5 s each on two workers: enough to be killed mid-way
# Not the default, so a resume that dropped the batch's options would give other risks.
OPTIONS = ["--no-gains", "--position-uncertainty", "12"]


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def url(request, tmp_path) -> Iterator[str]:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'batch.db'}"
    else:
        yield request.getfixturevalue("postgres_database")


def assess_batch(*args: str) -> list[str]:
    return [sys.executable, "-m", "prreach_gcs.cli", "assess-batch", *args]


def resume(batch_id: int, common: list[str]) -> subprocess.CompletedProcess[str]:
    command = assess_batch("--resume", str(batch_id), *common)
    return subprocess.run(command, capture_output=True, text=True, timeout=600, check=False)


def the_running_batch(store, process: subprocess.Popen, log: Path) -> AssessmentBatch | None:
    assert process.poll() is None, log.read_text()
    running = store.running_batches()
    if not running:
        return None
    (batch,) = running
    batch = store.batch(batch.id)
    return batch if any(i.status is AssessmentStatus.DONE for i in batch.items) else None


@pytest.mark.timeout(900)
def test_a_killed_assess_batch_is_resumed_with_what_it_stored_kept(url, tmp_path):
    files = []
    for index in range(MISSIONS):
        files.append(str(tmp_path / f"m{index:02d}.plan"))
        shutil.copy(MISSION, files[-1])
    out = tmp_path / "out"
    common = ["--out", str(out), "--db", url, "--workers", "2"]
    log_path = tmp_path / "first.log"
    log = log_path.open("wb")
    first = subprocess.Popen(
        assess_batch(*files, *common, *OPTIONS),
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=die_with_parent,
    )  # fmt: skip
    store = create_store(url)
    try:
        batch = poll_until(lambda: the_running_batch(store, first, log_path), 300,
                           "the batch's first mission", interval_s=0.2)  # fmt: skip
        refused = resume(batch.id, common)
        assert refused.returncode == 2, refused.stderr
        assert f"batch {batch.id} is being run by {batch.worker}, which is alive" in refused.stderr
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=30)

        left = store.batch(batch.id)
        assert left.status is BatchStatus.RUNNING and left.worker == batch.worker
        kept = {i.id: i.assessment_id for i in left.items if i.status is AssessmentStatus.DONE}
        assert 0 < len(kept) < MISSIONS, "the batch was not mid-way when killed"
        lease = replica_lease_key(left.worker)
        poll_until(lambda: lease not in live_replicas(store), 30, "the dead process's lease")

        resumed = resume(batch.id, common)
        assert resumed.returncode == 0, resumed.stderr
        assert f"batch {batch.id}: {MISSIONS} assessed, 0 failed" in resumed.stdout
        done = store.batch(batch.id)
    finally:
        if first.poll() is None:  # the test failed before the kill
            kill_group(first)
        store.dispose()
        log.close()
    assert done.status is BatchStatus.DONE and done.worker not in (None, left.worker)
    assert [(i.status, i.error) for i in done.items] == [(AssessmentStatus.DONE, None)] * MISSIONS
    # What the dead process stored is kept, not assessed again; the rest ran on its options.
    assert {i.id: i.assessment_id for i in done.items if i.id in kept} == kept
    assert len({i.assessment_id for i in done.items}) == MISSIONS
    first_risk = next(i.risk for i in left.items if i.id in kept)
    assert [i.risk for i in done.items] == [first_risk] * MISSIONS
    summary = json.loads((out / "summary.json").read_text())
    assert [(entry["file"], entry["risk"]) for entry in summary] == [
        (file, first_risk) for file in files
    ]


def test_resume_refuses_what_it_cannot_do_and_only_summarises_a_finished_batch(tmp_path, capsys):
    db, out = str(tmp_path / "b.db"), str(tmp_path / "out")
    assert main(["assess-batch", "--out", out, "--db", db]) == 2
    assert main(["assess-batch", str(MISSION), "--resume", "1", "--out", out, "--db", db]) == 2
    assert main(["assess-batch", "--resume", "7", "--out", out, "--db", db]) == 2
    err = capsys.readouterr().err
    assert err.count("error: give mission files or --resume BATCH_ID (not both)") == 2
    assert f"error: no batch 7 in {db}" in err

    store = create_store(db)
    try:
        batch = store.start_batch([("a.plan", "abc", "{}")], worker="gone")
        (item,) = batch.items
        store.finish_batch_item(item.id, verdict="accept", risk=1e-5)
        store.finish_batch(batch.id, BatchStatus.DONE)
    finally:
        store.dispose()
    assert main(["assess-batch", "--resume", str(batch.id), "--out", out, "--db", db]) == 0
    assert f"batch {batch.id} was done already" in capsys.readouterr().out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary == [
        {"file": "a.plan", "sha256": "abc", "verdict": "accept", "risk": 1e-5, "error": None}
    ]

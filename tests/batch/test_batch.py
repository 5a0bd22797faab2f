"""Batch assessment on a real Dask scheduler with two workers: the same figures as
``prreach-gcs assess``, failures recorded without stopping the batch, the map shipped once."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from dask.distributed import Client, get_task_stream

from prreach_gcs.batch import read_sources, run_batch
from prreach_gcs.batch.tasks import assess_text
from prreach_gcs.cli import main
from prreach_gcs.maps import load_map
from prreach_gcs.mission import DEFAULT_CRUISE_SPEED_M_S
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.store import BatchStatus, Verdict, create_store

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = [
    ROOT / "missions" / "center_city_east_short_hop.plan",
    ROOT / "missions" / "center_city_east_short_hop.waypoints",
    ROOT / "missions" / "center_city_east_dense_blocks.plan",
]


@pytest.fixture
def files(tmp_path) -> list[str]:
    """Three good missions, one malformed and one missing file, in that order."""
    paths = []
    for mission in MISSIONS:
        shutil.copy(mission, tmp_path / mission.name)
        paths.append(str(tmp_path / mission.name))
    (tmp_path / "broken.plan").write_text('{"fileType": "Plan", "mission": {"items": [}', "utf-8")
    return [*paths, str(tmp_path / "broken.plan"), str(tmp_path / "absent.plan")]


def assess_json(path: str, tmp_path: Path) -> dict:
    out = tmp_path / (Path(path).name + ".json")
    assert main(["assess", path, "--json", str(out)]) in (0, 1)
    return json.loads(out.read_text())


def test_assess_batch_on_a_scheduler_matches_assess_and_records_failures(
    dask_scheduler, files, tmp_path
):
    database = tmp_path / "batch.db"
    command = [
        sys.executable, "-m", "prreach_gcs.cli", "assess-batch", *files,
        "--out", str(tmp_path / "out"), "--scheduler", dask_scheduler, "--db", str(database),
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 1, result.stderr  # two files failed
    assert "3 assessed, 2 failed" in result.stdout
    assert "failed: " + files[3] in result.stderr

    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [entry["file"] for entry in summary] == files
    assert [set(entry) for entry in summary] == [{"file", "sha256", "verdict", "risk", "error"}] * 5
    for entry in summary[:3]:
        expected = assess_json(entry["file"], tmp_path)
        assert entry["error"] is None
        assert entry["verdict"] == expected["verdict"]
        assert entry["risk"] == pytest.approx(expected["risk"], abs=1e-12, rel=0)
    broken, absent = summary[3], summary[4]
    assert broken["verdict"] is None and broken["sha256"] is not None
    assert broken["error"].startswith(files[3] + ": ") and "JSON" in broken["error"]
    assert absent["sha256"] is None and "No such file" in absent["error"]

    store = create_store(str(database))
    try:
        (batch,) = [store.batch(1)]
        assert batch.status is BatchStatus.DONE and batch.total == 5
        by_file = {item.file: item for item in batch.items}
        assert set(by_file) == set(files)
        for entry in summary:
            item = by_file[entry["file"]]
            assert (item.sha256, item.error, item.risk) == (
                entry["sha256"], entry["error"], entry["risk"],
            )  # fmt: skip
            assert item.verdict == (entry["verdict"] and Verdict(entry["verdict"]))
        stored = {a.id: a for a in store.assessments()}
        assert len(stored) == 3
        for entry in summary[:3]:
            assessment = stored[by_file[entry["file"]].assessment_id]
            assert assessment.risk == entry["risk"]
            assert store.mission(assessment.mission_id).sha256 == entry["sha256"]
    finally:
        store.dispose()


def test_the_map_goes_to_each_worker_once_and_each_mission_is_one_task(
    dask_scheduler, files, tmp_path
):
    store = create_store(f"sqlite:///{tmp_path / 'tasks.db'}")
    named = load_map("default")
    config = AssessmentConfig(solve_gains=False)
    try:
        with Client(dask_scheduler) as client, get_task_stream(client) as stream:
            report = run_batch(
                read_sources(files[:3] * 2),  # six tasks over two workers
                client=client, named=named, config=config, store=store, cruise_speed_m_s=10.0,
            )  # fmt: skip
    finally:
        store.dispose()
    assert not report.failed
    tasks = [entry for entry in stream.data if entry["key"].startswith("assess-")]
    assert len(tasks) == 6
    assert {entry["worker"] for entry in tasks} == set(client_workers(dask_scheduler))
    # Every worker held the map before its tasks ran: no task fetched data from a peer.
    transfers = [s for entry in tasks for s in entry["startstops"] if s["action"] == "transfer"]
    assert transfers == []
    risks = [outcome.assessment.risk for outcome in report.outcomes]
    assert risks[:3] == risks[3:]  # a file's figures do not depend on the worker


def client_workers(address: str) -> list[str]:
    with Client(address) as client:
        return list(client.scheduler_info()["workers"])


def test_a_batch_checks_a_plans_geofence_as_assess_does(fenced_short_hop, tmp_path):
    path = fenced_short_hop
    outcome = assess_text(path.name, path.read_text(), load_map("default"), AssessmentConfig(),
                          DEFAULT_CRUISE_SPEED_M_S)  # fmt: skip
    expected = assess_json(str(path), tmp_path)
    assert outcome.assessment is not None and outcome.error is None
    document = outcome.assessment.to_dict()
    assert document["verdict"] == expected["verdict"] == "reject"
    assert document["reason"] == expected["reason"]
    assert document["reason"].startswith("reach set leaves the geofence: ")
    assert document["fence_breaches"] == expected["fence_breaches"]

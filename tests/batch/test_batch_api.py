"""``POST /api/v1/assessment-batches`` over real HTTP (uvicorn) on a real Dask scheduler with
two workers: 202 at once with every mission queued, items that go queued -> running -> done
or failed, the same figures as ``prreach-gcs assess``, a bad file failed alone, and one
organisation's batch hidden from another."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import httpx
import pytest

from prreach_gcs.api.app import create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.batch import connect
from prreach_gcs.batch.runner import BatchRunner
from prreach_gcs.cli import main
from prreach_gcs.store import Role, create_store
from prreach_gcs.store.access import create_token
from sim.harness import poll_until

ROOT = Path(__file__).resolve().parents[2]
HOP = ROOT / "missions" / "center_city_east_short_hop.plan"
HOP_WPL = ROOT / "missions" / "center_city_east_short_hop.waypoints"
# Seconds of work, so that its running state is seen by a poll; the hops can finish between two.
DELIVERY = ROOT / "missions" / "center_city_east_delivery.plan"
ORDER = {"queued": 0, "running": 1, "done": 2, "failed": 2}


@pytest.fixture
def api(dask_scheduler, tmp_path):
    store = create_store(f"sqlite:///{tmp_path / 'api.db'}")
    runner = BatchRunner(store, functools.partial(connect, dask_scheduler))
    server = ApiServer(create_app(store=store, batches=runner), "127.0.0.1", 0).start()
    tokens = {
        name: create_token(store, name=name, role=role, operator=org)[1]
        for name, role, org in (
            ("acme", Role.OPERATOR, "acme"),
            ("other", Role.OPERATOR, "other"),
            ("faa", Role.REGULATOR, None),
        )
    }
    try:
        yield server.url, tokens
    finally:
        server.stop()
        runner.close()
        store.dispose()


def auth(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def test_a_batch_through_the_api(api, tmp_path):
    url, tokens = api
    body = {
        "missions": [
            {"name": HOP.name, "content": HOP.read_text()},
            {"name": "broken.plan", "content": '{"fileType": "Plan", "mission": '},
            {"name": HOP_WPL.name, "content": HOP_WPL.read_text()},
            {"name": DELIVERY.name, "content": DELIVERY.read_text()},
        ]
    }
    seen: dict[str, list[str]] = {}  # each file's statuses, as polled
    with httpx.Client(base_url=url, timeout=30) as http:
        denied = http.post("/api/v1/assessment-batches", json=body, headers=auth(tokens["faa"]))
        assert denied.status_code == 403
        accepted = http.post("/api/v1/assessment-batches", json=body, headers=auth(tokens["acme"]))
        assert accepted.status_code == 202, accepted.text
        location = accepted.headers["Location"]
        assert accepted.json()["total"] == 4 and location.endswith(f"/{accepted.json()['id']}")

        def finished():
            batch = http.get(location, headers=auth(tokens["acme"])).json()
            assert sum(batch["counts"].values()) == 4
            assert [item["file"] for item in batch["items"]] == [
                m["name"] for m in body["missions"]
            ]
            for item in batch["items"]:
                seen.setdefault(item["file"], []).append(item["status"])
                assert batch["counts"][item["status"]] >= 1
            return batch if batch["status"] != "running" else None

        batch = poll_until(finished, 300, "the batch to finish", interval_s=0.2)
        assert batch["status"] == "done"
        assert batch["counts"] == {"queued": 0, "running": 0, "done": 3, "failed": 1}
        for statuses in seen.values():  # never backwards
            assert [ORDER[s] for s in statuses] == sorted(ORDER[s] for s in statuses)
        assert "running" in seen[DELIVERY.name]
        items = {item["file"]: item for item in batch["items"]}
        broken = items["broken.plan"]
        assert broken["status"] == "failed" and "JSON" in broken["error"]
        assert broken["risk"] is None

        out = tmp_path / "hop.json"
        assert main(["assess", str(HOP), "--json", str(out)]) in (0, 1)
        expected = json.loads(out.read_text())
        hop = items[HOP.name]
        assert hop["status"] == "done" and hop["error"] is None
        assert hop["risk"] == pytest.approx(expected["risk"], abs=1e-12, rel=0)
        assert hop["verdict"] == expected["verdict"]
        # The assessment is acme's: listed for acme, and its figures are the batch's.
        stored = http.get(
            f"/api/v1/assessments/{hop['assessment_id']}", headers=auth(tokens["acme"])
        )
        assert stored.status_code == 200 and stored.json()["risk"] == hop["risk"]

        assert http.get(location, headers=auth(tokens["other"])).status_code == 404
        listed = http.get("/api/v1/assessment-batches", headers=auth(tokens["other"])).json()
        assert listed["items"] == []
        assert http.get(location, headers=auth(tokens["faa"])).status_code == 200
        empty = http.post("/api/v1/assessment-batches", json={"missions": []},
                          headers=auth(tokens["acme"]))  # fmt: skip
        assert empty.status_code == 422

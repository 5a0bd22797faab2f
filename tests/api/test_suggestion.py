"""Route suggestions through the API: an operator asks, the worker searches and assesses the
variant, everyone who may read the assessment sees the result (one real search, on SQLite:
the store side is the assessment's own, covered on both databases elsewhere)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prreach_gcs.api import ApiSettings, create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.mission import Command, parse_plan
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.service.jobs import AssessmentQueue
from sim.harness import poll_until
from tests.api.conftest import Api, RecordingFleet, seed

ROOT = Path(__file__).resolve().parents[2]
PLAN = json.loads((ROOT / "missions" / "center_city_east_short_hop.plan").read_text())
EXCLUSION = {"circle": {"center": PLAN["mission"]["plannedHomePosition"][:2], "radius": 3.0},
             "inclusion": False, "version": 1}  # fmt: skip
PLAN["geoFence"]["circles"] = [EXCLUSION]  # where it takes off: every variant breaches it
MISSION = json.dumps(PLAN)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def api(db_opener, tmp_path_factory):
    with db_opener("sqlite", tmp_path_factory.mktemp("suggest")) as open_store:
        store = open_store()
        queue = AssessmentQueue(store, render_png=assessment_png)
        fleet = RecordingFleet()
        app = create_app(ApiSettings(), store=store, fleet=fleet, queue=queue)
        server = ApiServer(app, "127.0.0.1", 0).start()
        try:
            yield Api(app, store, server, fleet, seed(store))
        finally:
            server.stop()
            queue.close()


def done(client, path: str, timeout_s: float) -> dict:
    return poll_until(
        lambda: (r := client.get(path).json())["status"] in ("done", "failed") and r,
        timeout_s, f"{path} to finish", interval_s=0.5,
    )  # fmt: skip


def test_an_operator_gets_a_lower_risk_route_with_its_figures_and_plan(api):
    with api.client(api.token("operator", "acme")) as acme:
        submitted = acme.post("/api/v1/assessments", content=MISSION,
                              headers={"content-type": "application/json"})  # fmt: skip
        original = done(acme, submitted.headers["location"], 240.0)
        assert original["status"] == "done", original
        assert original["result"]["fence_breaches"][0]["zone"] == "inside exclusion zone 0"
        path = f"{submitted.headers['location']}/suggestion"
        assert acme.get(path).json()["status"] == "none"
        assert acme.post(path, json={"corridor_m": 10}).status_code == 422  # under 30 m
        with api.client(api.token("regulator")) as regulator:
            assert regulator.post(path, json={}).status_code == 403
        with api.client(api.token("operator", "globex")) as globex:
            assert globex.post(path, json={}).status_code == 404
            assert globex.get(path).status_code == 404
        started = acme.post(path, json={"corridor_m": 150})
        assert started.status_code == 202 and started.headers["location"] == path
        assert started.json()["status"] in ("queued", "running")
        assert acme.post(path, json={}).status_code == 409  # one search at a time
        finished = done(acme, path, 400.0)
        assert finished["status"] == "done", finished
        result = finished["result"]
        assert result["risk_before"] == original["risk"]
        assert result["risk_after"] < 0.5 * result["risk_before"]
        assert result["verdict"] == ("accept" if result["accepted"] else "reject")
        assert result["extra_distance_m"] > 0 and result["extra_time_s"] > 0
        variant = acme.get(finished["links"]["suggested"]).json()
        assert variant["status"] == "done" and variant["risk"] == result["risk_after"]
        # Its reach set still enters the exclusion circle at home: reject whatever the risk.
        assert variant["reason"].startswith("reach set leaves the geofence: ")
        assert not result["accepted"] and result["verdict"] == "reject"
        assert variant["id"] == result["assessment_id"] != original["id"]
        before = parse_plan(MISSION, source="original")
        after = parse_plan(json.dumps(result["plan"]), source="suggested")
        for items in (before.items, after.items):
            assert items[0].command == Command.NAV_TAKEOFF and items[-1].command == Command.NAV_LAND
        fixed = [(i.latitude_deg, i.longitude_deg) for i in (after.items[0], after.items[-1])]
        assert fixed == [
            (i.latitude_deg, i.longitude_deg) for i in (before.items[0], before.items[-1])
        ]
        assert after.digest() != before.digest()
        assert result["plan"]["geoFence"]["circles"] == [EXCLUSION]
        assert variant["result"]["fence_breaches"][0]["zone"] == "inside exclusion zone 0"
    with api.client(api.token("regulator")) as regulator:
        assert regulator.get(path).json()["result"]["risk_after"] == result["risk_after"]
        audit = regulator.get("/api/v1/audit", params={"limit": 100}).json()["items"]
    asked = [e for e in audit if e["action"].endswith("/suggestion")]
    assert sorted(e["status_code"] for e in asked) == [202, 403, 404, 409, 422]

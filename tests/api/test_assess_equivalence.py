"""An assessment submitted through the API equals ``prreach-gcs assess`` on the same file."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from prreach_gcs.cli import main

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = {
    "center_city_east_short_hop.plan": "application/json",
    "center_city_east_short_hop.waypoints": "text/plain",
}
pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def cli_results(tmp_path_factory) -> dict[str, dict]:
    """``prreach-gcs assess FILE --json OUT`` of every mission, once per session."""
    out = tmp_path_factory.mktemp("cli")
    results = {}
    for name in MISSIONS:
        target = out / f"{name}.json"
        code = main(["assess", str(ROOT / "missions" / name), "--json", str(target)])
        assert code in (0, 1)  # accept or reject, not an error
        results[name] = json.loads(target.read_text())
    return results


def submit_and_wait(
    client, name: str, media_type: str, timeout_s: float = 240.0, **options: str
) -> dict:
    body = (ROOT / "missions" / name).read_bytes()
    response = client.post("/api/v1/assessments", params={"name": name, **options},
                           content=body, headers={"content-type": media_type})  # fmt: skip
    assert response.status_code == 202, response.text
    assert response.json()["status"] == "queued"
    location = response.headers["location"]
    assert location == f"/api/v1/assessments/{response.json()['id']}"
    deadline = time.monotonic() + timeout_s
    statuses = []
    while time.monotonic() < deadline:
        detail = client.get(location).json()
        statuses.append(detail["status"])
        if detail["status"] in ("done", "failed"):
            assert set(statuses) <= {"queued", "running", detail["status"]}
            return detail
        time.sleep(0.25)
    raise AssertionError(f"{name}: not done after {timeout_s} s ({statuses[-1]})")


@pytest.mark.parametrize("name", MISSIONS)
def test_api_assessment_equals_the_cli(api, cli_results, name):
    expected = cli_results[name]
    with api.client(api.token("operator", "acme")) as client:
        detail = submit_and_wait(client, name, MISSIONS[name])
        geometry = client.get(detail["links"]["geometry"]).json()
        plot = client.get(detail["links"]["plot"])
    assert detail["status"] == "done", detail["error"]
    assert detail["operator"] == "acme"
    assert detail["risk"] == pytest.approx(expected["risk"], rel=0, abs=1e-12)
    assert detail["success_probability"] == pytest.approx(
        expected["success_probability"], rel=0, abs=1e-12
    )
    assert detail["verdict"] == expected["verdict"]
    assert detail["threshold"] == expected["threshold"]
    assert detail["result"]["legs"] == expected["legs"]
    assert len(detail["gain_sets"]) == len(expected["gain_sets"])
    for stored, solved in zip(detail["gain_sets"], expected["gain_sets"], strict=True):
        assert (stored["cause"], stored["outcome"]) == (solved["cause"], solved["outcome"])
        assert stored["risk"] == pytest.approx(solved["risk"], rel=0, abs=1e-12)
        assert stored["verification"]["verified"] == solved["verified"]
    legs = {row["leg"] for row in detail["risks"]}
    assert legs == {None, *range(len(expected["legs"]))}
    kinds = [f["properties"]["kind"] for f in geometry["features"]]
    assert kinds[0] == "mission" and kinds.count("footprint") > len(expected["legs"])
    lon, lat = geometry["features"][0]["geometry"]["coordinates"][0]
    assert 39.9 < lat < 40.0 and -75.2 < lon < -75.1  # Center City East, in WGS84
    assert plot.headers["content-type"] == "image/png" and len(plot.content) > 10_000


def test_the_hazard_model_option_is_assessed_and_stored(api, tmp_path):
    """``?hazard_model=uniform`` assesses as ``assess --hazard-model uniform`` does, and the
    assessment stores it (its options, its result's assumptions); the default is city."""
    name = "center_city_east_short_hop.plan"
    target = tmp_path / "uniform.json"
    code = main(["assess", str(ROOT / "missions" / name), "--hazard-model", "uniform",
                 "--json", str(target)])  # fmt: skip
    assert code in (0, 1)
    expected = json.loads(target.read_text())
    with api.client(api.token("operator", "acme")) as client:
        detail = submit_and_wait(client, name, "application/json", hazard_model="uniform")
    assert detail["status"] == "done", detail["error"]
    assert detail["result"]["assumptions"]["hazard_model"] == "uniform"
    assert detail["risk"] == pytest.approx(expected["risk"], rel=0, abs=1e-12)
    record = api.store.assessment(detail["id"])
    assert record.options["hazard_model"] == "uniform"

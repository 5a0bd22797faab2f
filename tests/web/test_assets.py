"""What the app serves for the dashboard: our pages and the pinned, licensed vendor files only;
and the two routes the dashboard adds to the API (the caller, an assessment's hazard map)."""

from __future__ import annotations

import base64
import json

import httpx
import pytest

from prreach_gcs.api.web import WEB_DIR
from prreach_gcs.maps import load_map
from prreach_gcs.mission import format_plan, load_mission
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission
from prreach_gcs.service.records import save_assessment
from tests.web.conftest import ROOT


@pytest.fixture
def client(dashboard):
    with httpx.Client(base_url=dashboard.url, timeout=30.0) as client:
        yield client


def bearer(dashboard, role: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {dashboard.tokens[role]}"}


def test_pages_and_pinned_assets_are_served_with_their_licences(client):
    assert "<title>prreach-gcs dashboard</title>" in client.get("/").text
    manifest = client.get("/vendor/manifest.json").json()
    package = json.loads((WEB_DIR / "package.json").read_text())
    assert {name: entry["version"] for name, entry in manifest.items()} == package["dependencies"]
    for name, entry in manifest.items():
        for entry_name in entry["files"]:
            path = WEB_DIR / "vendor" / name / entry_name
            for file in sorted(path.rglob("*")) if path.is_dir() else [path]:
                served = client.get(f"/vendor/{file.relative_to(WEB_DIR / 'vendor')}")
                assert served.status_code == 200 and served.content == file.read_bytes(), file
        assert "Copyright" in client.get(f"/vendor/{name}/LICENSE").text
    for path in ("/js/main.js", "/css/app.css", "/favicon.svg"):
        assert client.get(path).status_code == 200, path


@pytest.mark.parametrize(
    "path",
    ["/package.json", "/package-lock.json", "/scripts/build.mjs",
     "/node_modules/leaflet/package.json", "/index.html/../package.json"],
)  # fmt: skip
def test_nothing_but_the_dashboard_is_served_from_web(client, path):
    assert client.get(path).status_code == 404


@pytest.mark.parametrize("role", ["operator", "regulator", "admin"])
def test_me_names_the_callers_role(dashboard, client, role):
    me = client.get("/api/v1/me", headers=bearer(dashboard, role)).json()
    assert (me["name"], me["role"]) == (f"web-{role}", role)
    assert me["operator"] == ("acme" if role == "operator" else None)
    assert dashboard.tokens[role] not in json.dumps(me)
    refused = client.get("/api/v1/me")
    assert refused.status_code == 401 and refused.headers["www-authenticate"] == "Bearer"


def test_an_assessments_hazard_map_overlay(dashboard, client):
    """The map the assessment was scored on, for whoever may read the assessment."""
    mission = load_mission(ROOT / "missions" / "center_city_east_short_hop.plan")
    named = load_map("default")
    config = AssessmentConfig(period_steps=20, horizon=10, solve_gains=False)
    assessment = assess_mission(mission, named.maps, named.frame, config=config, map_name="default")
    record = save_assessment(dashboard.store, assessment, format_plan(mission)).assessment
    headers = bearer(dashboard, "regulator")
    meta = client.get(f"/api/v1/assessments/{record.id}/hazard-map", headers=headers).json()
    assert meta["name"] == "default"
    (south, west), (north, east) = meta["bounds"]
    assert 39.9 < south < north < 40.0 and -75.2 < west < east < -75.1  # Center City East
    assert len(meta["palette"]) >= 2 and all(c.startswith("#") for c in meta["palette"])
    assert set(meta["layers"]) == {"person", "building"}
    for outcome, layer in meta["layers"].items():
        assert 0 == layer["min"] < layer["max"] <= 1 and "probability" in layer["units"]
        prefix, data = layer["image"].split(",", 1)
        assert prefix == "data:image/png;base64", outcome
        assert base64.b64decode(data)[:8] == b"\x89PNG\r\n\x1a\n"
    assert client.get(f"/api/v1/assessments/{record.id}/hazard-map").status_code == 401
    missing = client.get("/api/v1/assessments/999/hazard-map", headers=headers)
    assert missing.status_code == 404

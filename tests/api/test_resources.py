"""Resources over HTTP: shapes, filters, pagination, errors as problem+json, the event stream."""

from __future__ import annotations

import json
import threading
import time

import httpx
import pytest

from prreach_gcs.store import EventKind
from tests.api.conftest import PLAN_TEXT

PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def regulator(api):
    with api.client(api.token("regulator")) as client:
        yield client


@pytest.fixture(scope="module")
def acme(api):
    with api.client(api.token("operator", "acme")) as client:
        yield client


def test_health_needs_no_token(api):
    with api.client() as client:
        assert client.get("/healthz").json() == {"status": "ok"}
        assert client.get("/readyz").json() == {"status": "ok"}


def test_openapi_and_docs_are_served_without_a_cdn(api):
    with api.client() as client:
        schema = client.get("/api/v1/openapi.json").json()
        page = client.get("/api/v1/docs")
        assets = [client.get(f"/api/v1/docs/assets/{name}") for name in
                  ("swagger-ui-bundle.js", "swagger-ui.css")]  # fmt: skip
    assert "/api/v1/assessments" in schema["paths"]
    assert schema["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"
    assert page.status_code == 200 and "/api/v1/docs/assets/swagger-ui-bundle.js" in page.text
    assert "cdn" not in page.text.lower() and "https://" not in page.text.split("<body>")[1]
    assert all(a.status_code == 200 and len(a.content) > 10_000 for a in assets)


def test_vehicle_shows_owner_live_state_and_active_gain_set(api, acme):
    vehicle = acme.get(f"/api/v1/vehicles/{api.seeds['acme'].vehicle}").json()
    assert vehicle["operator"] == "acme"
    assert vehicle["live"]["mode"] == "AUTO.LOITER"
    assert vehicle["live"]["position"] == {
        "latitude_deg": 39.95, "longitude_deg": -75.15, "altitude_m": 12.0
    }  # fmt: skip
    assert vehicle["links"]["events"].endswith(f"/vehicles/{vehicle['id']}/events")


def test_assessment_detail_has_figures_table_gain_sets_and_links(api, acme):
    seeds = api.seeds["acme"]
    detail = acme.get(f"/api/v1/assessments/{seeds.assessment}").json()
    assert detail["status"] == "done" and detail["verdict"] == "accept"
    assert detail["risk"] == pytest.approx(1e-5) and detail["threshold"] == 1e-3
    assert {"leg": 0, "cause": "wind", "outcome": "person", "risk": 1e-5} in detail["risks"]
    assert [g["id"] for g in detail["gain_sets"]] == [seeds.gain_set]
    assert detail["links"]["geometry"] == f"/api/v1/assessments/{seeds.assessment}/geometry"
    assert detail["artifacts_ready"] is False  # seeded without geometry or plot
    assert acme.get(detail["links"]["geometry"]).status_code == 404
    assert acme.get(f"/api/v1/assessments/{seeds.submission}").json()["artifacts_ready"] is True
    submitted = acme.get(f"/api/v1/assessments/{seeds.submission}/geometry")
    assert submitted.headers["content-type"] == "application/geo+json"
    assert submitted.json()["type"] == "FeatureCollection"
    plot = acme.get(f"/api/v1/assessments/{seeds.submission}/plot.png")
    assert plot.headers["content-type"] == "image/png" and plot.content.startswith(b"\x89PNG")


def test_assessment_detail_says_why_it_rejects_whatever_the_risk(api, acme):
    mission = api.store.add_mission(PLAN_TEXT + " off the map", name="nyc.plan")
    off_map = api.store.add_assessment(
        mission.id, vehicle_id=api.seeds["acme"].vehicle, threshold=1e-3, risk=0.0,
        success_probability=1.0, verdict="reject", engine_version="test",
        result={"risk": 0.0, "verdict": "reject", "reason": "outside the hazard map"},
    )  # fmt: skip
    detail = acme.get(f"/api/v1/assessments/{off_map.id}").json()
    assert detail["verdict"] == "reject" and detail["reason"] == "outside the hazard map"
    seeded = acme.get(f"/api/v1/assessments/{api.seeds['acme'].assessment}").json()
    assert seeded["reason"] is None  # the risk decided that one


def test_gain_set_has_its_matrix_and_verification(api, acme):
    gain_set = acme.get(f"/api/v1/gain-sets/{api.seeds['acme'].gain_set}").json()
    assert len(gain_set["matrix"]) == 4 and all(len(row) == 12 for row in gain_set["matrix"])
    assert gain_set["verification"] == {"verified": True}
    assert gain_set["status"] == "computed" and gain_set["origin"] == "offline"


def test_lists_filter_by_operator_vehicle_verdict_and_time(api, regulator):
    acme, globex = api.seeds["acme"], api.seeds["globex"]
    by_org = regulator.get("/api/v1/assessments", params={"operator": "globex"}).json()
    assert {a["id"] for a in by_org["items"]} == {globex.assessment, globex.submission}
    by_vehicle = regulator.get("/api/v1/flights", params={"vehicle_id": acme.vehicle}).json()
    assert [f["id"] for f in by_vehicle["items"]] == [acme.flight]
    rejected = regulator.get("/api/v1/assessments", params={"verdict": "reject"}).json()
    assert all(a["verdict"] == "reject" for a in rejected["items"])
    future = regulator.get("/api/v1/events", params={"since": "2999-01-01T00:00:00Z"}).json()
    assert future["items"] == []
    past = regulator.get("/api/v1/events", params={"until": "2000-01-01T00:00:00+00:00"})
    assert past.json()["items"] == []


def test_cursor_pagination_walks_every_event_once(api, regulator):
    vehicle = api.seeds["acme"].vehicle
    for n in range(7):
        api.store.record_event(EventKind.RISK_TO_GO, vehicle_id=vehicle, details={"n": n})
    everything = regulator.get("/api/v1/events", params={"limit": 500}).json()["items"]
    seen, cursor = [], None
    while True:
        params = {"limit": 3} | ({} if cursor is None else {"cursor": cursor})
        page = regulator.get("/api/v1/events", params=params).json()
        assert len(page["items"]) <= 3
        seen += [e["id"] for e in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == [e["id"] for e in everything] == sorted(seen, reverse=True)


@pytest.mark.parametrize(
    ("path", "params"),
    [
        ("/api/v1/events", {"limit": 0}),
        ("/api/v1/events", {"limit": 501}),
        ("/api/v1/events", {"cursor": "abc"}),
        ("/api/v1/events", {"since": "2026-01-01T00:00:00"}),  # no time zone
        ("/api/v1/assessments", {"verdict": "maybe"}),
        ("/api/v1/vehicles/x", {}),
    ],
)
def test_bad_query_is_a_422_problem_naming_the_parameter(regulator, path, params):
    response = regulator.get(path, params=params)
    assert response.status_code == 422
    assert response.headers["content-type"] == PROBLEM
    problem = response.json()
    assert problem["status"] == 422 and problem["title"] == "Unprocessable Entity"
    named = next(iter(params), "vehicle_id")
    assert any(named in error["location"] for error in problem["errors"])


def test_an_unknown_hazard_model_is_a_422_problem_and_the_option_is_in_the_openapi(api, acme):
    response = acme.post(
        "/api/v1/assessments", params={"hazard_model": "suburb"}, content=PLAN_TEXT,
        headers={"content-type": "application/json"},
    )  # fmt: skip
    assert response.status_code == 422 and response.headers["content-type"] == PROBLEM
    assert any("hazard_model" in error["location"] for error in response.json()["errors"])
    with api.client() as client:
        spec = client.get("/api/v1/openapi.json").json()
    parameters = spec["paths"]["/api/v1/assessments"]["post"]["parameters"]
    (option,) = [p for p in parameters if p["name"] == "hazard_model"]
    choices = option["schema"].get("anyOf", [option["schema"]])
    assert {value for choice in choices for value in choice.get("enum", [])} == {"uniform", "city"}


def test_unknown_ids_are_404_problems(regulator):
    for path in ("/api/v1/vehicles/999999", "/api/v1/assessments/999999", "/api/v1/nowhere"):
        response = regulator.get(path)
        assert response.status_code == 404 and response.headers["content-type"] == PROBLEM


def test_mission_errors_name_file_item_and_field(acme):
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": 12,
            "vehicleType": 2,
            "cruiseSpeed": 10,
            "hoverSpeed": 5,
            "plannedHomePosition": [39.95, -75.15, 12],
            "items": [{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0]}],
        },
    }
    response = acme.post("/api/v1/assessments", params={"name": "bad.plan"}, json=plan)
    assert response.status_code == 422, response.text
    (error,) = response.json()["errors"]
    assert error["file"] == "bad.plan" and error["item"] == 0 and error["field"]
    assert "bad.plan" in response.json()["detail"] and "item 0" in response.json()["detail"]
    wpl = acme.post("/api/v1/assessments", content="QGC WPL 110\n0\t1\t0\t16\n",
                    headers={"content-type": "text/plain"})  # fmt: skip
    assert wpl.status_code == 422 and wpl.json()["errors"][0]["item"] == 0


def test_wrong_content_type_is_415_and_big_bodies_413(api, acme):
    assert acme.post("/api/v1/assessments", content=b"x",
                     headers={"content-type": "image/png"}).status_code == 415  # fmt: skip
    big = b"x" * (1_048_576 + 1)
    declared = acme.post("/api/v1/assessments", content=big,
                         headers={"content-type": "text/plain"})  # fmt: skip
    assert declared.status_code == 413 and declared.headers["content-type"] == PROBLEM

    def chunks():
        for _ in range(20):
            yield b"y" * 65536

    streamed = acme.post("/api/v1/assessments", content=chunks(),
                         headers={"content-type": "text/plain"})  # fmt: skip
    assert streamed.status_code == 413
    assert "1048576 bytes" in streamed.json()["detail"]
    with api.client(api.token("regulator")) as client:
        audit = client.get("/api/v1/audit", params={"limit": 2}).json()["items"]
    assert [entry["status_code"] for entry in audit] == [413, 413]


def test_garbage_never_gets_a_500(acme):
    for body, kind in ((b"\xff\xfe\x00", "text/plain"), (b"{", "application/json"),
                       (b"[]", "application/json"), (b"null", "application/json")):  # fmt: skip
        response = acme.post("/api/v1/assessments", content=body, headers={"content-type": kind})
        assert response.status_code == 422, (body, response.text)
    assert acme.put("/api/v1/vehicles/1/arm-threshold", content=b"{").status_code == 422
    assert acme.put("/api/v1/vehicles/1/arm-threshold", json={"threshold": 2}).status_code == 422


def _read_stream(url: str, headers: dict, want: int, out: list, ready: threading.Event) -> None:
    with httpx.stream("GET", url, headers=headers, timeout=30) as response:
        ready.set()
        message: dict[str, str] = {}
        for line in response.iter_lines():
            if line.startswith(("id:", "event:", "data:")):
                key, _, value = line.partition(":")
                message[key] = value.strip()
            elif not line and "data" in message:
                out.append(message)
                message = {}
                if len(out) >= want:
                    return


def test_event_stream_delivers_new_events_and_resumes_after_last_event_id(api):
    token = api.token("operator", "acme")
    headers = {"Authorization": f"Bearer {token}"}
    acme_vehicle, globex_vehicle = api.seeds["acme"].vehicle, api.seeds["globex"].vehicle
    live: list[dict] = []
    ready = threading.Event()
    reader = threading.Thread(
        target=_read_stream,
        args=(f"{api.url}/api/v1/events/stream", headers, 2, live, ready),
        daemon=True,
    )
    reader.start()
    assert ready.wait(10)
    time.sleep(0.5)  # the stream has taken its starting point
    first = api.store.record_event(EventKind.HAZARD_DETECTED, vehicle_id=acme_vehicle,
                                   details={"cause": "wind"})  # fmt: skip
    api.store.record_event(EventKind.HAZARD_DETECTED, vehicle_id=globex_vehicle)  # not acme's
    second = api.store.record_event(EventKind.VERIFIED, vehicle_id=acme_vehicle)
    reader.join(15)
    assert [m["id"] for m in live] == [str(first.id), str(second.id)]
    assert live[0]["event"] == "hazard_detected"
    assert json.loads(live[0]["data"])["details"] == {"cause": "wind"}
    resumed: list[dict] = []
    _read_stream(f"{api.url}/api/v1/events/stream", headers | {"Last-Event-ID": str(first.id)},
                 1, resumed, threading.Event())  # fmt: skip
    assert [m["id"] for m in resumed] == [str(second.id)]

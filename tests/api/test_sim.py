"""The API in the service process, on real MAVLink links to the simulator.

A wind hazard's events reach the SSE stream and ``/vehicles/{id}/events``; the vehicle's live
state comes from its link; an operator's controls reach its session; ``operator=`` assigns the
vehicles the links discover (``serve --operator``).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import httpx
import numpy as np
import pytest

from prreach_gcs.api import create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import (
    CommandClient,
    MavlinkEndpoint,
    MissionClient,
    MissionType,
    ParamClient,
    wait_for,
)
from prreach_gcs.link import MissionItem as LinkItem
from prreach_gcs.maps import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.fleet import GroundFleet
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import EventKind
from prreach_gcs.store.access import create_token
from sim.harness import poll_until

ROOT = Path(__file__).resolve().parents[2]
MALL = ROOT / "missions" / "independence-mall-hop.waypoints"
MALL_HOME = "39.9505025,-75.1495915,12"
MALL_FRAME = LocalFrame(39.9505025, -75.1495915, 12.0)
ARM, SET_MODE, RALLY_POINT = 400, 176, 5100
pytestmark = pytest.mark.slow


@pytest.fixture
def linked(service_sims, store):
    """A simulator, the ground service with its API, and an operator's MAVLink link."""
    sim = service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    config = ServiceConfig(
        assessment=AssessmentConfig(threshold=1e-4, period_steps=20, horizon=10),
        hazards=HazardConfig(wind_threshold_m_s=6.0),
        mission_poll_s=2.0,
    )
    service = GroundService(
        [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"],
        store=store,
        hazard_map=load_map("default"),
        config=config,
        options=ServiceOptions(operator="acme"),
        render_png=assessment_png,
    ).start()
    server = ApiServer(create_app(store=store, fleet=GroundFleet(service)), "127.0.0.1", 0)
    server.start()
    link = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    try:
        assert wait_for(link, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
        yield sim, store, service, server, link
    finally:
        link.close()
        server.stop()
        service.stop()


def token(store, role, operator=None) -> dict[str, str]:
    _, value = create_token(store, name=f"{role}-{operator}", role=role, operator=operator)
    return {"Authorization": f"Bearer {value}"}


def stream_until(url, headers, kind, found: list, stop: threading.Event) -> None:
    with httpx.stream("GET", f"{url}/api/v1/events/stream", headers=headers, timeout=60) as r:
        for line in r.iter_lines():
            if stop.is_set():
                return
            if line.startswith("data:"):
                event = json.loads(line[5:])
                found.append(event)
                if event["kind"] == kind:
                    return


def test_a_hazard_reaches_the_stream_and_the_vehicle_events(linked):
    sim, store, service, server, link = linked
    acme, globex = token(store, "operator", "acme"), token(store, "operator", "globex")
    streamed: list[dict] = []
    stop = threading.Event()
    reader = threading.Thread(
        target=stream_until,
        args=(server.url, acme, "hazard_detected", streamed, stop),
        daemon=True,
    )
    reader.start()
    vehicle = 1 + sim.instance
    MissionClient(link, vehicle).upload(link_items_from_mission(load_mission(MALL)))
    session = poll_until(lambda: service.session(vehicle), 15.0, "a vehicle session")
    assert session.assessed.wait(90.0), "no assessment stored"
    with httpx.Client(base_url=server.url, headers=acme, timeout=30) as client:
        (assessment,) = client.get("/api/v1/assessments").json()["items"]
        geometry = poll_until(
            lambda: client.get(assessment["links"]["geometry"]).status_code == 200,
            30.0, "the vehicle assessment's geometry",
        )  # fmt: skip
        assert geometry and assessment["vehicle_id"] == session.vehicle_id
        plot = client.get(assessment["links"]["plot"])
        assert plot.headers["content-type"] == "image/png" and len(plot.content) > 10_000
        state = client.get(f"/api/v1/vehicles/{session.vehicle_id}").json()
        assert state["operator"] == "acme"  # assigned on discovery
        assert state["live"]["connected"] and state["live"]["mode"]
        position = poll_until(
            lambda: client.get(f"/api/v1/vehicles/{session.vehicle_id}").json()["live"]["position"],
            10.0, "a position",
        )  # fmt: skip
        assert abs(position["latitude_deg"] - 39.9505) < 0.01
        ParamClient(link, vehicle).set("SIH_WIND_E", 9.0, 9)
        reader.join(60.0)
        stop.set()
        assert streamed and streamed[-1]["kind"] == "hazard_detected", [e["kind"] for e in streamed]
        assert streamed[-1]["details"]["cause"] == "wind"
        assert all(e["vehicle_id"] == session.vehicle_id for e in streamed)
        events = client.get(f"/api/v1/vehicles/{session.vehicle_id}/events",
                            params={"kind": "hazard_detected"}).json()["items"]  # fmt: skip
        assert [e["id"] for e in events] == [streamed[-1]["id"]]
        poll_until(
            lambda: client.get(f"/api/v1/vehicles/{session.vehicle_id}").json()["live"]["hazards"],
            10.0, "the hazard in the live state",
        )  # fmt: skip
    with httpx.Client(base_url=server.url, headers=globex, timeout=30) as client:
        assert client.get(f"/api/v1/vehicles/{session.vehicle_id}").status_code == 404
        assert client.get("/api/v1/events").json()["items"] == []


def test_operator_controls_reach_the_vehicle_session(linked):
    sim, store, service, server, link = linked
    vehicle = 1 + sim.instance
    MissionClient(link, vehicle).upload(link_items_from_mission(load_mission(MALL)))
    session = poll_until(lambda: service.session(vehicle), 15.0, "a vehicle session")
    assert session.assessed.wait(90.0), "no assessment stored"
    session.assessed.clear()
    with httpx.Client(base_url=server.url, headers=token(store, "operator", "acme")) as client:
        path = f"/api/v1/vehicles/{session.vehicle_id}"
        answer = client.put(f"{path}/arm-threshold", json={"threshold": 0.25})
        assert answer.status_code == 200 and answer.json()["live"]["arm_threshold"] == 0.25
        assert session.arm_threshold == 0.25
        assert client.post(f"{path}/reassess").status_code == 202
    assert session.assessed.wait(90.0), "the mission was not assessed again"
    assessed = store.events(vehicle_id=session.vehicle_id, kinds=[EventKind.ASSESSED])
    assert len(assessed) == 2


# One database: the flight is the point here; the records are the other tests' on both.
@pytest.mark.parametrize("open_store", ["sqlite"], indirect=True)
def test_an_operator_diverts_to_the_rally_point_and_the_sim_flies_it(linked):
    """Wind in flight: the ranking's divert goes to the vehicle's rally point; an operator
    commands it through the API (a regulator cannot), the sim repositions there, and lands."""
    sim, store, service, server, link = linked
    vehicle = 1 + sim.instance
    rally = np.array([100.0, -40.0])  # north, east of home: an open lot west of the route
    lat, lon = MALL_FRAME.to_wgs84(*rally)[:2]
    rally_item = LinkItem(0, 5, RALLY_POINT, x=round(lat * 1e7), y=round(lon * 1e7),
                          mission_type=MissionType.RALLY)  # fmt: skip
    client = MissionClient(link, vehicle)
    client.upload([rally_item], MissionType.RALLY)
    client.upload(link_items_from_mission(load_mission(MALL)))
    session = poll_until(lambda: service.session(vehicle), 15.0, "a vehicle session")
    assert session.assessed.wait(90.0), "no assessment stored"
    assert len(session.rally) == 1
    commands = CommandClient(link, vehicle)
    assert commands.long(ARM, 1.0).accepted
    assert commands.long(SET_MODE, 1.0, 4.0, 4.0).accepted  # AUTO.MISSION
    ParamClient(link, vehicle).set("SIH_WIND_E", 9.0, 9)
    (ranked, *_) = poll_until(
        lambda: store.events(kinds=[EventKind.CONTINGENCIES]), 90.0, "a contingency ranking"
    )
    divert = next(o for o in ranked.details["ranking"] if o["action"] == "divert")
    assert divert["spot"] == "rally point 0"
    path = f"/api/v1/vehicles/{session.vehicle_id}/contingency"
    regulator_token = token(store, "regulator")
    with httpx.Client(base_url=server.url, headers=regulator_token) as regulator:
        assert regulator.post(path, json={"action": "divert"}).status_code == 403
    assert store.events(kinds=[EventKind.CONTINGENCY_COMMANDED]) == []
    with httpx.Client(base_url=server.url, headers=token(store, "operator", "acme")) as acme:
        answer = acme.post(path, json={"action": "divert"})
        assert answer.status_code == 200, answer.text
        assert answer.json() == {"action": "divert", "command": 192, "result": 0,
                                 "accepted": True}  # fmt: skip
        arrived = poll_until(
            lambda: np.linalg.norm(session.kinematics.position_ned_m[:2] - rally) < 3.0,
            90.0, "the vehicle at the rally point",
        )  # fmt: skip
        assert arrived
        assert acme.post(path, json={"action": "land_now"}).json()["accepted"]
    poll_until(lambda: not session.armed, 90.0, "landed and disarmed")
    assert np.linalg.norm(session.kinematics.position_ned_m[:2] - rally) < 3.0
    assert session.kinematics.position_ned_m[2] > -0.5  # on the ground
    commanded = store.events(kinds=[EventKind.CONTINGENCY_COMMANDED])
    assert [e.details["action"] for e in commanded] == ["divert", "land_now"]
    assert all(e.details["accepted"] for e in commanded)
    target = commanded[0].details["target_wgs84"]
    assert abs(target[0] - lat) < 1e-6 and abs(target[1] - lon) < 1e-6
    with httpx.Client(base_url=server.url, headers=regulator_token) as regulator:
        entries = regulator.get("/api/v1/audit").json()["items"]
    audited = [e for e in entries if e["action"].endswith("/contingency")]
    assert [e["status_code"] for e in audited] == [200, 200, 403], audited

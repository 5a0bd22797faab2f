"""The ground service against the simulator over real UDP: assessment, arm gate, wind response."""

from __future__ import annotations

from pathlib import Path

import pytest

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
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.contingencies import Action
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import EventKind, GainOrigin, GainStatus, Verdict, create_store
from sim.harness import poll_until

ROOT = Path(__file__).resolve().parents[2]
MALL = ROOT / "missions" / "independence-mall-hop.waypoints"
MALL_HOME = "39.9505025,-75.1495915,12"
DENSE = ROOT / "missions" / "center_city_east_dense_blocks.plan"  # home: the sim's default
SERVICE_SYSID = 245
ARM, INJECT_FAILURE, FAILURE_WRONG = 400, 420, 4


def wait_until(condition, timeout_s: float, what: str, store=None, sim=None):
    try:
        return poll_until(condition, timeout_s, what)
    except TimeoutError as timeout:
        timeline = (
            ""
            if store is None
            else "\n".join(
                f"{e.wall_time:%H:%M:%S.%f} {e.kind.value} {e.details}" for e in store.events()
            )
        )
        log = "" if sim is None else sim.log_text()[-4000:]
        raise AssertionError(f"{timeout}\n{timeline}\n{log}") from None


def start(service_sims, tmp_path, *, threshold: float, home: str | None, solve_gains: bool = True):
    sim = service_sims.start(speed=1.0, extra_args=("--home", home) if home else ())
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    config = ServiceConfig(
        assessment=AssessmentConfig(
            threshold=threshold, period_steps=20, horizon=10, solve_gains=solve_gains
        ),
        hazards=HazardConfig(wind_threshold_m_s=6.0),
        mission_poll_s=2.0,
    )
    service = GroundService(
        [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"],
        store=store,
        hazard_map=load_map("default"),
        config=config,
        options=ServiceOptions(sysid=SERVICE_SYSID),
    ).start()
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 15.0), sim.log_text()
    return sim, store, service, operator


@pytest.fixture
def running(service_sims, tmp_path, request):
    threshold, home, solve_gains = request.param
    sim, store, service, operator = start(
        service_sims, tmp_path, threshold=threshold, home=home, solve_gains=solve_gains
    )
    yield sim, store, service, operator
    operator.close()
    service.stop()
    store.dispose()


def upload_and_wait_for_assessment(sim, store, service, operator, path=MALL):
    vehicle = 1 + sim.instance
    MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(path)))
    session = wait_until(lambda: service.session(vehicle), 10.0, "a vehicle session")
    assert session.assessed.wait(60.0), "no assessment stored"
    return vehicle, session


def arm(operator, vehicle) -> int:
    params = ParamClient(operator, vehicle)
    params.set("COM_ARM_AUTH_ID", SERVICE_SYSID, 6)
    params.set("COM_ARM_AUTH_REQ", 1, 6)
    params.set("COM_ARM_AUTH_TO", 3.0, 9)
    return CommandClient(operator, vehicle, timeout_s=4.0, retries=1).long(ARM, 1.0).result


@pytest.mark.parametrize("running", [(1e-4, MALL_HOME, True)], indirect=True)
def test_safe_mission_is_assessed_and_arming_granted(running):
    sim, store, service, operator = running
    vehicle, session = upload_and_wait_for_assessment(sim, store, service, operator)
    (assessment,) = store.assessments(vehicle_id=session.vehicle_id)
    assert assessment.verdict is Verdict.ACCEPT
    assert arm(operator, vehicle) == 0
    kinds = [e.kind for e in store.events(vehicle_id=session.vehicle_id)]
    assert EventKind.CONNECTED in kinds and EventKind.ASSESSED in kinds
    assert EventKind.ARM_GRANTED in kinds


# The long dense-blocks route: assessment only (its gain solves take minutes on a busy CI box).
@pytest.mark.parametrize("running", [(1e-4, None, False)], indirect=True)
def test_over_threshold_mission_is_denied(running):
    sim, store, service, operator = running
    vehicle, session = upload_and_wait_for_assessment(sim, store, service, operator, DENSE)
    assert session.assessment is not None and session.assessment.risk > 1e-4
    assert arm(operator, vehicle) != 0
    denied = store.events(kinds=[EventKind.ARM_DENIED])
    assert denied and "exceeds the threshold" in denied[0].details["message"]


def inject(hazard: str, operator, vehicle) -> None:
    params = ParamClient(operator, vehicle)
    if hazard == "wind":
        params.set("SIH_WIND_E", 9.0, 9)
        return
    params.set("SYS_FAILURE_EN", 1, 6)
    unit = {"motor": 101, "gps": 4}[hazard]
    assert CommandClient(operator, vehicle).long(INJECT_FAILURE, unit, FAILURE_WRONG, 1).accepted


@pytest.mark.parametrize("running", [(1e-4, MALL_HOME, True)], indirect=True)
@pytest.mark.parametrize(("hazard", "cause"), [("wind", "wind"), ("motor", "rotor"),
                                               ("gps", "sensor")])  # fmt: skip
def test_hazard_is_detected_and_answered_with_a_verified_gain_set(running, hazard, cause):
    sim, store, service, operator = running
    vehicle, session = upload_and_wait_for_assessment(sim, store, service, operator)
    params = ParamClient(operator, vehicle)
    before = int(params.get("PRR_GAIN_ID").value)
    inject(hazard, operator, vehicle)
    verified = wait_until(lambda: store.events(kinds=[EventKind.VERIFIED]), 30.0,
                          "a verified gain set", store, sim)  # fmt: skip
    detected = store.events(kinds=[EventKind.HAZARD_DETECTED])
    assert detected[0].details["cause"] == cause
    gain_id = verified[-1].details["gain_id"]
    assert int(params.get("PRR_GAIN_ID").value) == gain_id != before
    (gain_set,) = [
        g for g in store.gain_sets(vehicle_id=session.vehicle_id) if g.gain_id == gain_id
    ]
    assert gain_set.status is GainStatus.VERIFIED and gain_set.origin in (
        GainOrigin.ONLINE, GainOrigin.OFFLINE,
    )  # fmt: skip
    latency = verified[-1].details["since_detection_s"]
    print(f"{hazard}: detection to verified {latency * 1e3:.0f} ms")


@pytest.mark.parametrize("running", [(1e-4, MALL_HOME, True)], indirect=True)
def test_a_restarted_service_keeps_every_record(running, tmp_path):
    sim, store, service, operator = running
    upload_and_wait_for_assessment(sim, store, service, operator)
    counts = (len(store.events()), len(store.assessments()), len(store.gain_sets()))
    service.stop()
    store.dispose()
    reopened = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    assert (len(reopened.events()), len(reopened.assessments()), len(reopened.gain_sets())) == (
        counts
    )
    reopened.dispose()


@pytest.mark.parametrize("running", [(1e-4, MALL_HOME, True)], indirect=True)
def test_a_hazard_in_flight_ranks_the_contingencies_and_the_operator_commands_rtl(running):
    sim, store, service, operator = running
    vehicle, session = upload_and_wait_for_assessment(sim, store, service, operator)
    assert arm(operator, vehicle) == 0
    assert CommandClient(operator, vehicle).long(176, 1.0, 4.0, 4.0).accepted  # AUTO.MISSION
    inject("wind", operator, vehicle)
    (ranked, *_) = wait_until(lambda: store.events(kinds=[EventKind.CONTINGENCIES]), 60.0,
                              "a contingency ranking", store, sim)  # fmt: skip
    ranking = ranked.details["ranking"]
    assert sorted(o["action"] for o in ranking) == sorted(a.value for a in Action)
    assert [o["risk_to_go"] for o in ranking] == sorted(o["risk_to_go"] for o in ranking)
    ack = session.command_contingency(Action.RETURN_TO_LAUNCH)
    assert ack.accepted
    (commanded,) = store.events(kinds=[EventKind.CONTINGENCY_COMMANDED])
    assert commanded.details["action"] == "return_to_launch" and commanded.details["accepted"]
    px4_rtl = 5 << 24 | 4 << 16  # AUTO.RTL
    heartbeat = wait_for(operator, lambda m: m.name == "HEARTBEAT" and m.compid == 1
                         and m["custom_mode"] == px4_rtl, 5.0)  # fmt: skip
    assert heartbeat is not None, "the vehicle did not switch to RTL"


MALL_FRAME = LocalFrame(39.9505025, -75.1495915, 12.0)
POLY_IN, CIRCLE_OUT, RALLY = 5001, 5004, 5100


def fence_item(seq: int, command: int, north: float, east: float, param1: float, kind: int):
    lat, lon = MALL_FRAME.to_wgs84(north, east)[:2]
    return LinkItem(seq, 5, command, param1=param1, x=round(lat * 1e7), y=round(lon * 1e7),
                    mission_type=kind)  # fmt: skip


@pytest.mark.parametrize("running", [(1e-4, MALL_HOME, False)], indirect=True)
def test_the_assessment_reports_footprints_that_leave_the_vehicles_fence(running):
    """The hop flies 250 m north and back: the inclusion square ends 5 m past its turn, and an
    exclusion circle 4 m off the route; the reach sets (+-5 m and more) cross both."""
    sim, store, service, operator = running
    vehicle = 1 + sim.instance
    corners = [(-50, -40), (-50, 40), (255, 40), (255, -40)]
    fence = [fence_item(i, POLY_IN, n, e, 4, 1) for i, (n, e) in enumerate(corners)]
    fence.append(fence_item(4, CIRCLE_OUT, 125.0, 20.0, 16.0, 1))
    client = MissionClient(operator, vehicle)
    client.upload(fence, MissionType.FENCE)
    client.upload([fence_item(0, RALLY, 100.0, -30.0, 0.0, 2)], MissionType.RALLY)
    vehicle, session = upload_and_wait_for_assessment(sim, store, service, operator)
    assert len(session.fence) == 2 and len(session.rally) == 1
    breaches = session.assessment.fence_breaches
    zones = {b["zone"] for b in breaches}
    assert zones == {"outside every inclusion zone", "inside exclusion zone 0"}, breaches
    legs = session.assessment.legs
    north_leg = next(leg for leg in legs if leg.end_ned_m[0] - leg.start_ned_m[0] > 200)
    outside = [b for b in breaches if b["zone"] == "outside every inclusion zone"]
    assert {b["leg"] for b in outside} <= {north_leg.index, north_leg.index + 1}
    assert all(0 < b["outside_m"] < 20 for b in breaches)
    assert {b["cause"] for b in breaches} == {"rotor", "sensor", "wind"}
    windows = session.assessment.mission_windows
    assert all(windows[b["window"]].leg == b["leg"] for b in breaches)
    assert len({b["window"] for b in breaches}) < len(windows) / 2  # most of the route is in
    (stored,) = store.assessments(vehicle_id=session.vehicle_id)
    assert stored.result["fence_breaches"] == breaches
    (assessed,) = store.events(kinds=[EventKind.ASSESSED])
    assert assessed.details["fence_breaches"] == len(breaches)
    # PX4 enforces the fence (GF_ACTION): the mission is rejected whatever its risk, and
    # arming is denied for that reason.
    assert stored.verdict is Verdict.REJECT and assessed.details["verdict"] == "reject"
    assert stored.result["reason"].startswith("reach set leaves the geofence: ")
    assert arm(operator, vehicle) != 0
    (denied,) = store.events(kinds=[EventKind.ARM_DENIED])
    assert denied.details["message"].startswith("mission rejected: reach set leaves the geofence")

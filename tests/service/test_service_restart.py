"""What a killed service leaves behind is repaired by the next one (issue 12)."""

from __future__ import annotations

import logging

from prreach_gcs.link import CommandClient, MavlinkEndpoint, MissionClient, wait_for
from prreach_gcs.maps import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import EventKind, create_store
from tests.service.test_service_sim import (
    ARM,
    MALL,
    MALL_HOME,
    SERVICE_SYSID,
    inject,
    wait_until,
)

FAST = ServiceConfig(
    assessment=AssessmentConfig(period_steps=20, horizon=10, solve_gains=False), mission_poll_s=2.0
)


def test_a_flight_left_open_is_closed_and_the_next_flight_gets_its_mission(service_sims, tmp_path):
    sim = service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    vehicle, url = 1 + sim.instance, f"udpin:127.0.0.1:{sim.ports['gcs_client']}"
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    # What kill -9 of the last service left: the vehicle's flight, never ended.
    record = store.upsert_vehicle(f"{url}#{vehicle}", system_id=vehicle)
    stale = store.start_flight(record.id)
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
    MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(MALL)))
    assert CommandClient(operator, vehicle).long(ARM, 1.0).accepted  # armed before we start
    service = GroundService(
        [url],
        store=store,
        hazard_map=load_map("default"),
        config=FAST,
        options=ServiceOptions(sysid=SERVICE_SYSID),
    ).start()
    try:
        wait_until(lambda: store.flight(stale.id).ended_at is not None, 15.0, "stale flight closed")
        wait_until(
            lambda: [f for f in store.flights(vehicle_id=record.id)[1:] if f.mission_id],
            30.0,
            "the new flight with its mission",
            store,
            sim,
        )
    finally:
        service.stop()
        operator.close()
        store.dispose()


def test_a_bad_home_position_is_one_log_line(service_sims, tmp_path, caplog):
    sim = service_sims.start(speed=1.0)
    vehicle, url = 1 + sim.instance, f"udpin:127.0.0.1:{sim.ports['gcs_client']}"
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    service = GroundService(
        [url],
        store=store,
        hazard_map=load_map("default"),
        config=FAST,
        options=ServiceOptions(sysid=SERVICE_SYSID),
    ).start()
    try:
        session = wait_until(lambda: service.session(vehicle), 30.0, "a vehicle session")
        # A HOME_POSITION with latitude 100 degrees from the vehicle's address, handed to the
        # session as its telemetry thread would (our simulator cannot be made to send one).
        with MavlinkEndpoint(0, None, sysid=vehicle, compid=1) as codec:
            frame = codec.encode("HOME_POSITION", latitude=1_000_000_000, longitude=0,
                                 altitude=0, x=0, y=0, z=0, q=[1, 0, 0, 0], approach_x=0,
                                 approach_y=0, approach_z=0)  # fmt: skip
            (bad,) = codec.decode(frame, session.router.endpoint.remote)
        with caplog.at_level(logging.WARNING):
            for _ in range(3):
                session._safely(session._handle, bad)
        lines = [r for r in caplog.records if "HOME_POSITION" in r.getMessage()]
        assert all("ignored" in r.getMessage() and r.exc_info is None for r in lines), lines
        assert not [r for r in caplog.records if r.exc_info], "no traceback"
    finally:
        service.stop()
        store.dispose()


def test_a_restarted_service_answers_a_hazard_at_once_with_the_stored_sets(service_sims, tmp_path):
    config = ServiceConfig(  # with gain solves: the re-assessment takes seconds
        assessment=AssessmentConfig(period_steps=20, horizon=10, solve_gains=True),
        hazards=HazardConfig(wind_threshold_m_s=6.0),
        # No online solve meets this deadline, so what flies first is the stored offline set
        # (with the usual 50 ms the anytime solver's set may already be in).
        response_deadline_s=1e-6,
    )
    sim = service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    vehicle, url = 1 + sim.instance, f"udpin:127.0.0.1:{sim.ports['gcs_client']}"
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    first = GroundService([url], store=store, hazard_map=load_map("default"), config=config,
                          options=ServiceOptions(sysid=SERVICE_SYSID)).start()  # fmt: skip
    try:
        assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
        MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(MALL)))
        wait_until(lambda: store.events(kinds=[EventKind.ASSESSED]), 120.0, "assessed", store)
        # sensor: the cause whose offline set meets its thresholds on this mission under the
        # city model (the rotor's and the wind's miss thresholds of 0 by round-off, ~1e-15)
        assert [g for g in store.gain_sets() if g.cause == "sensor" and g.details.get("verified")]
    finally:
        first.stop()
    second = GroundService([url], store=store, hazard_map=load_map("default"), config=config,
                           options=ServiceOptions(sysid=SERVICE_SYSID)).start()  # fmt: skip
    try:
        wait_until(lambda: len(store.events(kinds=[EventKind.MISSION_CHANGED])) == 2, 30.0,
                   "the restarted service re-assessing", store, sim)  # fmt: skip
        inject("gps", operator, vehicle)
        verified = wait_until(lambda: store.events(kinds=[EventKind.VERIFIED]), 30.0,
                              "the hazard answered", store, sim)  # fmt: skip
        assert len(store.events(kinds=[EventKind.ASSESSED])) == 1, "answered before re-assessed"
        assert verified[0].details["origin"] == "offline"
    finally:
        operator.close()
        second.stop()
        store.dispose()

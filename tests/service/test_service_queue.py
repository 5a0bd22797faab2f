"""A hazard detected while the mission is still being assessed is queued and answered when
the assessment ends, never dropped (issue 12)."""

from __future__ import annotations

from prreach_gcs.link import MavlinkEndpoint, MissionClient, ParamClient, wait_for
from prreach_gcs.maps import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import EventKind, create_store
from tests.service.test_service_sim import MALL, MALL_HOME, SERVICE_SYSID, wait_until


def test_a_hazard_during_the_assessment_is_answered_after_it(service_sims, tmp_path):
    sim = service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    url, vehicle = f"udpin:127.0.0.1:{sim.ports['gcs_client']}", 1 + sim.instance
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    config = ServiceConfig(  # with gain solves: the assessment takes seconds
        assessment=AssessmentConfig(period_steps=20, horizon=10, solve_gains=True),
        hazards=HazardConfig(wind_threshold_m_s=6.0),
    )
    service = GroundService([url], store=store, hazard_map=load_map("default"), config=config,
                            options=ServiceOptions(sysid=SERVICE_SYSID)).start()  # fmt: skip
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    try:
        assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
        MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(MALL)))
        wait_until(lambda: store.events(kinds=[EventKind.MISSION_CHANGED]), 30.0,
                   "the assessment started", store, sim)  # fmt: skip
        ParamClient(operator, vehicle).set("SIH_WIND_E", 9.0, 9)
        session = service.session(vehicle)
        wait_until(lambda: session._pending, 20.0, "the hazard queued", store, sim)
        assert not store.events(kinds=[EventKind.ASSESSED]), "detected before the assessment"
        verified = wait_until(lambda: store.events(kinds=[EventKind.VERIFIED]), 120.0,
                              "the queued hazard answered", store, sim)  # fmt: skip
        assert verified
        failed = store.events(kinds=[EventKind.FAILED])
        assert not [e for e in failed if e.details.get("error") == "no assessed mission"]
        (detected,) = store.events(kinds=[EventKind.HAZARD_DETECTED])
        assert detected.details["cause"] == "wind"
    finally:
        operator.close()
        service.stop()
        store.dispose()

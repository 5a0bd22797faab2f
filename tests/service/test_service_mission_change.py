"""A mission replaced mid-flight, with the same number of items, is noticed through PX4's
mission checksum (MISSION_CURRENT.mission_id) and re-assessed at once (issue 12)."""

from __future__ import annotations

from prreach_gcs.link import CommandClient, MavlinkEndpoint, MissionClient, wait_for
from prreach_gcs.maps import load_map
from prreach_gcs.mission import parse_mission
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.store import EventKind, create_store
from tests.service.test_service_restart import FAST
from tests.service.test_service_sim import (
    ARM,
    MALL,
    MALL_HOME,
    SERVICE_SYSID,
    upload_and_wait_for_assessment,
    wait_until,
)


def test_a_mission_replaced_while_armed_is_reassessed_at_once(service_sims, tmp_path):
    sim = service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    url = f"udpin:127.0.0.1:{sim.ports['gcs_client']}"
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    service = GroundService(
        [url],
        store=store,
        hazard_map=load_map("default"),
        config=FAST,
        options=ServiceOptions(sysid=SERVICE_SYSID),
    ).start()
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    try:
        assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
        vehicle, session = upload_and_wait_for_assessment(sim, store, service, operator)
        first = session.mission
        assert CommandClient(operator, vehicle).long(ARM, 1.0).accepted
        wait_until(lambda: session._armed, 10.0, "the service sees the vehicle armed")
        # The same four items, the turning point 50 m further north.
        moved = parse_mission(MALL.read_text().replace("39.952754", "39.953204"))
        assert len(moved.items) == len(first.items)
        MissionClient(operator, vehicle).upload(link_items_from_mission(moved))
        changed = wait_until(
            lambda: [e for e in store.events(kinds=[EventKind.MISSION_CHANGED])
                     if e.details["sha256"] != first.digest()],
            10.0, "the replaced mission noticed", store, sim,
        )  # fmt: skip
        assert changed[0].details["sha256"] == session.mission.digest() != first.digest()
    finally:
        operator.close()
        service.stop()
        store.dispose()

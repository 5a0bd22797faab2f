"""One vehicle, one peer: spoofed datagrams on the service's port neither capture the link,
nor create vehicles, nor trigger a response (issue 12)."""

from __future__ import annotations

import threading
import time

from prreach_gcs.link import MavlinkEndpoint, wait_for
from prreach_gcs.maps import load_map
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.store import EventKind, create_store
from sim.harness import SimProcess, claim_instance
from tests.conftest import SERVICE_SIM_ARGS
from tests.service.test_service_restart import FAST
from tests.service.test_service_sim import (
    MALL_HOME,
    SERVICE_SYSID,
    upload_and_wait_for_assessment,
)

GCS_HEARTBEAT = {"type": 6, "autopilot": 8, "base_mode": 0, "custom_mode": 0,
                 "system_status": 4, "mavlink_version": 3}  # fmt: skip
QUAD_HEARTBEAT = {**GCS_HEARTBEAT, "type": 2, "autopilot": 12}
WIND = {"time_usec": 0, "wind_x": 0.0, "wind_y": 25.0, "wind_z": 0.0, "var_horiz": 0.1,
        "var_vert": 0.1, "wind_alt": 40.0, "horiz_accuracy": 0.5, "vert_accuracy": 0.5}  # fmt: skip


def test_spoofed_datagrams_neither_capture_the_link_nor_steer_the_service(tmp_path):
    claim = claim_instance()
    sim = SimProcess(claim.instance, speed=1.0, log_path=tmp_path / "sim.log",
                     extra_args=(*SERVICE_SIM_ARGS, "--home", MALL_HOME))  # fmt: skip
    url = f"udpin:127.0.0.1:{sim.ports['gcs_client']}"
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    service = GroundService(
        [url],
        store=store,
        hazard_map=load_map("default"),
        config=FAST,
        options=ServiceOptions(sysid=SERVICE_SYSID),
    ).start()
    vehicle = 1 + claim.instance
    spoofer = MavlinkEndpoint(0, ("127.0.0.1", sim.ports["gcs_client"]), sysid=vehicle, compid=1)
    try:
        spoofer.send("HEARTBEAT", **GCS_HEARTBEAT)  # before the vehicle speaks
        time.sleep(0.5)
        sim.start()
        operator = MavlinkEndpoint(
            sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
        )
        with operator:
            assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
            _, session = upload_and_wait_for_assessment(sim, store, service, operator)
        assert service.routers[url].endpoint.remote == ("127.0.0.1", sim.ports["gcs_vehicle"])
        threads = threading.active_count()
        # 150 other "vehicles", and the real vehicle's id from the spoofer's port.
        for sysid in range(2, 152):
            with MavlinkEndpoint(0, ("127.0.0.1", sim.ports["gcs_client"]), sysid=sysid,
                                 compid=1) as other:  # fmt: skip
                other.send("HEARTBEAT", **QUAD_HEARTBEAT)
        for _ in range(50):
            spoofer.send("HEARTBEAT", **QUAD_HEARTBEAT)
            spoofer.send("WIND_COV", **WIND)
            time.sleep(0.04)
        time.sleep(2.0)
        assert len(service.sessions) == 1 and session.connected
        assert threading.active_count() <= threads + 2
        assert store.events(kinds=[EventKind.HAZARD_DETECTED]) == []
        assert service.routers[url].endpoint.remote == ("127.0.0.1", sim.ports["gcs_vehicle"])
    finally:
        spoofer.close()
        service.stop()
        store.dispose()
        sim.stop()
        claim.release()

"""The service on a signed GCS link (``serve --signing-key``): it signs what it sends, so the
keyed simulator takes its gain writes, and it hears only correctly signed frames."""

from __future__ import annotations

import os

from prreach_gcs.link import MavlinkEndpoint, ParamClient, wait_for
from prreach_gcs.maps import load_map
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.store import EventKind, create_store
from tests.service.test_service_restart import FAST
from tests.service.test_service_sim import (
    MALL_HOME,
    SERVICE_SYSID,
    upload_and_wait_for_assessment,
    wait_until,
)


def test_a_signed_link_answers_a_hazard_with_verified_gains(service_sims, tmp_path):
    key = os.urandom(32)
    key_file = tmp_path / "gcs.key"
    key_file.write_text(key.hex())
    key_file.chmod(0o600)
    sim = service_sims.start(
        speed=1.0, extra_args=("--home", MALL_HOME, "--signing-key", str(key_file))
    )
    url = f"udpin:127.0.0.1:{sim.ports['gcs_client']}"
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    service = GroundService([url], store=store, hazard_map=load_map("default"), config=FAST,
                            options=ServiceOptions(sysid=SERVICE_SYSID),
                            signing_keys={url: key}).start()  # fmt: skip
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    try:
        assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
        vehicle, _ = upload_and_wait_for_assessment(sim, store, service, operator)
        ParamClient(operator, vehicle).set("SIH_WIND_E", 9.0, 9)  # the API link is unsigned
        verified = wait_until(lambda: store.events(kinds=[EventKind.VERIFIED]), 60.0,
                              "a verified gain set on the signed link", store, sim)  # fmt: skip
        assert (
            int(ParamClient(operator, vehicle).get("PRR_GAIN_ID").value)
            == (verified[-1].details["gain_id"])
        )
        assert "rejected unsigned" not in sim.log_text()
    finally:
        operator.close()
        service.stop()
        store.dispose()

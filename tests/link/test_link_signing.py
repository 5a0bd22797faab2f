"""MAVLink 2 signing on the GCS link: unsigned gain writes and commands are refused there."""

from __future__ import annotations

import os

import pytest

from prreach_gcs.engine.dynamics import discrete_model, lqr_gain
from prreach_gcs.link import (
    CommandClient,
    GainStatus,
    LinkTimeoutError,
    MavlinkEndpoint,
    MissionClient,
    ParamClient,
    upload_gain_set,
    wait_for,
)

ARM = 400


@pytest.fixture
def signed_sim(sims, tmp_path):
    key = os.urandom(32)
    key_file = tmp_path / "gcs.key"
    key_file.write_text(key.hex())
    key_file.chmod(0o600)
    return sims.start(extra_args=("--signing-key", str(key_file))), key


def _gcs(sim, key: bytes | None) -> MavlinkEndpoint:
    link = MavlinkEndpoint(
        sim.ports["gcs_client"],
        ("127.0.0.1", sim.ports["gcs_vehicle"]),
        sysid=255,
        compid=190,
        signing_key=key,
    )
    assert wait_for(link, lambda m: m.name == "HEARTBEAT", 15.0), sim.log_text()
    return link


def test_signed_client_commits_gains_and_commands(signed_sim) -> None:
    sim, key = signed_sim
    with _gcs(sim, key) as link:
        heartbeat = wait_for(link, lambda m: m.name == "HEARTBEAT", 5.0)
        assert heartbeat is not None and heartbeat.signed, "the vehicle signs its GCS link"
        params = ParamClient(link, 1 + sim.instance)
        result = upload_gain_set(params, lqr_gain(discrete_model()) * 1.1, 3)
        assert result.status is GainStatus.VERIFIED, result.message
        assert CommandClient(link, 1 + sim.instance).long(ARM, 1.0).accepted


def test_unsigned_gain_writes_and_commands_are_dropped(signed_sim) -> None:
    sim, key = signed_sim
    with _gcs(sim, None) as link:
        params = ParamClient(link, 1 + sim.instance, timeout_s=0.2, retries=2)
        for name, value, kind in (("MPC_XY_CRUISE", 6.0, 9), ("COM_ARM_AUTH_REQ", 0, 6),
                                  ("SIH_WIND_E", 20.0, 9)):  # fmt: skip
            with pytest.raises(LinkTimeoutError):  # as PX4: no unsigned write of any parameter
                params.set(name, value, kind)
        with pytest.raises(LinkTimeoutError):
            MissionClient(link, 1 + sim.instance, timeout_s=0.2, retries=1).clear()
        with pytest.raises(LinkTimeoutError):
            params.set("PRR_K0_0", 1.0, 9)
        with pytest.raises(LinkTimeoutError):
            params.set("PRR_GAIN_ID", 4, 6)
        with pytest.raises(LinkTimeoutError):
            CommandClient(link, 1 + sim.instance, timeout_s=0.2, retries=1).long(ARM, 1.0)
    with _gcs(sim, key) as signed:  # reads need a signature too
        assert ParamClient(signed, 1 + sim.instance).get("PRR_GAIN_ID").value == 0
    api = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=254, compid=190
    )
    with api:
        assert wait_for(api, lambda m: m.name == "HEARTBEAT", 5.0)
        assert CommandClient(api, 1 + sim.instance).long(ARM, 1.0).accepted  # API link open
    assert "rejected unsigned PARAM_SET on signed gcs link" in sim.log_text()

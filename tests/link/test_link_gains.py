"""Gain sets over the GCS link (UDP 14550 + i): commit, refusal, and the old set staying active.

One test drives the protocol with plain pymavlink (an independent client); the others use
``prreach_gcs.link.upload_gain_set``, which the service will use.
"""

from __future__ import annotations

import struct
import time

import numpy as np
import pytest
from pymavlink import mavutil

from prreach_gcs.engine.dynamics import discrete_model, lqr_gain
from prreach_gcs.link import (
    GainStatus,
    MavlinkEndpoint,
    ParamClient,
    ParamType,
    gain_param_name,
    upload_gain_set,
    wait_for,
)

NOMINAL_K = lqr_gain(discrete_model())


def _gcs(sim) -> MavlinkEndpoint:
    link = MavlinkEndpoint(
        sim.ports["gcs_client"], ("127.0.0.1", sim.ports["gcs_vehicle"]), sysid=255, compid=190
    )
    assert wait_for(link, lambda m: m.name == "HEARTBEAT", 15.0), sim.log_text()
    return link


def _read_matrix(params: ParamClient) -> np.ndarray:
    return np.array(
        [[params.get(gain_param_name(r, c)).value for c in range(12)] for r in range(4)]
    )


def test_pymavlink_stages_and_commits_a_gain_set(sims) -> None:
    sim = sims.start()
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{sim.ports['gcs_client']}", source_system=255
    )
    try:
        assert conn.wait_heartbeat(timeout=15), sim.log_text()
        target = conn.target_system
        K = np.round(NOMINAL_K * 1.1, 4)

        def param_set(name: str, value: float, kind: int) -> object:
            # As the parameter protocol asks of a GCS: re-send until the echo comes.  The sim
            # at speed 20 streams ~650 frames/s; whatever this socket has not read yet (the
            # backlog behind the first HEARTBEAT, while pymavlink imports its MAVLink 2
            # dialect) fills its receive buffer, and the kernel drops an echo arriving then.
            while conn.recv_match(blocking=False) is not None:
                pass  # read the backlog first, so the echo finds room
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                conn.mav.param_set_send(target, 1, name.encode(), value, kind)
                resend_at = time.monotonic() + 0.5
                while (left := resend_at - time.monotonic()) > 0:
                    msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=left)
                    if msg is not None and msg.param_id == name:
                        return msg
            pytest.fail(f"no PARAM_VALUE echo for {name} in 5 s of re-sends")

        for (r, c), value in np.ndenumerate(K):
            echo = param_set(
                gain_param_name(r, c), float(value), mavutil.mavlink.MAV_PARAM_TYPE_REAL32
            )
            assert echo.param_value == pytest.approx(value, rel=1e-6)
        bytewise_7 = struct.unpack("<f", struct.pack("<i", 7))[0]  # PX4 INT32 encoding
        echo = param_set("PRR_GAIN_ID", bytewise_7, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
        assert echo.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 7
    finally:
        conn.close()
    with _gcs(sim) as link:
        params = ParamClient(link, 1 + sim.instance)
        assert params.get("PRR_GAIN_ID").value == 7
        np.testing.assert_allclose(_read_matrix(params), K, rtol=1e-6)


def test_uploader_verifies_a_stable_set(sims) -> None:
    sim = sims.start()
    with _gcs(sim) as link:
        params = ParamClient(link, 1 + sim.instance)
        result = upload_gain_set(params, NOMINAL_K * 1.2, 42)
        assert result.status is GainStatus.VERIFIED, result.message
        assert result.active_id == 42
        np.testing.assert_allclose(_read_matrix(params), NOMINAL_K * 1.2, rtol=1e-6)
        statustext = wait_for(
            link, lambda m: m.name == "STATUSTEXT" and "42 active" in m["text"], 2.0
        )
        assert statustext is not None or "PRR gain set 42 active" in sim.log_text()


def test_the_sim_answers_a_whole_burst_of_writes_and_reads(sims) -> None:
    """All 48 PARAM_SETs, then all 48 reads, sent back to back (a window of 48): every one is
    answered with its own value, so nothing is sent twice (the timeout only bounds a loss)."""
    sim = sims.start()
    K = NOMINAL_K * 1.3
    staged = {gain_param_name(r, c): float(v) for (r, c), v in np.ndenumerate(K)}
    with _gcs(sim) as link:
        params = ParamClient(link, 1 + sim.instance, timeout_s=60.0, retries=0)
        sent_before = link.sent
        echoes = params.set_many({n: (v, ParamType.REAL32) for n, v in staged.items()}, window=48)
        reads = params.read_back(staged, window=48)
        assert link.sent - sent_before == 96
        for name, value in staged.items():
            assert echoes[name].value == pytest.approx(value, rel=1e-6)
            assert reads[name].value == pytest.approx(value, rel=1e-6)
        # staged, not flown: the active set is still the nominal one until a commit
        assert params.get("PRR_GAIN_ID").value == 0


@pytest.mark.parametrize(
    ("label", "K", "reason"),
    [
        ("unstable", np.zeros((4, 12)), "unstable"),
        ("nan", np.where(np.arange(48).reshape(4, 12) == 17, np.nan, NOMINAL_K), "non-finite"),
        ("sign-flipped", -NOMINAL_K, "unstable"),
    ],
)
def test_refused_sets_keep_the_old_one_active(sims, label, K, reason) -> None:
    sim = sims.start()
    with _gcs(sim) as link:
        params = ParamClient(link, 1 + sim.instance)
        assert upload_gain_set(params, NOMINAL_K * 0.9, 5).status is GainStatus.VERIFIED
        result = upload_gain_set(params, K, 6)
        assert result.status is GainStatus.REFUSED, f"{label}: {result.message}"
        assert result.active_id == 5
        assert params.get("PRR_GAIN_ID").value == 5
        np.testing.assert_allclose(_read_matrix(params), NOMINAL_K * 0.9, rtol=1e-6)
    assert f"PRR gains 6 refused: {reason}" in sim.log_text()


def test_incomplete_set_is_refused(sims) -> None:
    sim = sims.start()
    with _gcs(sim) as link:
        params = ParamClient(link, 1 + sim.instance)
        for col in range(12):  # only the first row of 48
            params.set(gain_param_name(0, col), float(NOMINAL_K[0, col] * 2), 9)
        echo = params.set("PRR_GAIN_ID", 9, 6)
        assert echo.value == 0, "an incomplete set must not become active"
        np.testing.assert_allclose(_read_matrix(params), NOMINAL_K, rtol=1e-6)
        # the staging was cleared: completing the row alone later cannot commit either
        echo = params.set("PRR_GAIN_ID", 9, 6)
        assert echo.value == 0
    assert "PRR gains 9 refused: 36 of 48 gains not staged" in sim.log_text()

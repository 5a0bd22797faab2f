"""Typed telemetry, MAVLink ids and the COMMAND_ACK builder, over real UDP sockets."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from prreach_gcs.link import MavlinkEndpoint, open_endpoint, send_command_ack, wait_for
from prreach_gcs.link.ids import (
    AMSL_FRAMES,
    GLOBAL_FRAMES,
    HOME_RELATIVE_FRAMES,
    TERRAIN_FRAMES,
    Command,
    Frame,
    Result,
)
from prreach_gcs.link.telemetry import home_position, is_armed, local_position


@pytest.fixture
def link():
    """A vehicle-side and a ground-side endpoint that know each other's address."""
    vehicle = MavlinkEndpoint(0, None, sysid=1, compid=1)
    ground = MavlinkEndpoint(0, ("127.0.0.1", vehicle.local_port), sysid=245, compid=190)
    vehicle.remote = ("127.0.0.1", ground.local_port)
    yield vehicle, ground
    vehicle.close()
    ground.close()


def received(endpoint: MavlinkEndpoint, name: str):
    message = wait_for(endpoint, lambda m: m.name == name, 5.0)
    assert message is not None, f"no {name}"
    return message


def test_home_and_local_position_decode_to_si_units(link):
    vehicle, ground = link
    vehicle.send(
        "HOME_POSITION", latitude=399505025, longitude=-751495915, altitude=12345,
        x=0, y=0, z=0, q=[1, 0, 0, 0], approach_x=0, approach_y=0, approach_z=0,
    )  # fmt: skip
    home = home_position(received(ground, "HOME_POSITION"))
    assert (home.latitude_deg, home.longitude_deg) == pytest.approx((39.9505025, -75.1495915))
    assert home.altitude_m == pytest.approx(12.345)
    vehicle.send("LOCAL_POSITION_NED", time_boot_ms=1, x=1.5, y=-2.0, z=-30.0,
                 vx=0.5, vy=0.0, vz=-1.0)  # fmt: skip
    local = local_position(received(ground, "LOCAL_POSITION_NED"))
    assert local.position_ned_m == (1.5, -2.0, -30.0)
    assert local.velocity_ned_m_s == (0.5, 0.0, -1.0)


@pytest.mark.parametrize("base_mode, armed", [(0, False), (128 | 1, True), (64 | 1, False)])
def test_armed_is_the_safety_armed_bit(link, base_mode, armed):
    vehicle, ground = link
    vehicle.send("HEARTBEAT", type=2, autopilot=12, base_mode=base_mode, custom_mode=0,
                 system_status=4, mavlink_version=3)  # fmt: skip
    assert is_armed(received(ground, "HEARTBEAT")) is armed


def test_command_ack_answers_the_request_to_its_sender(link):
    vehicle, ground = link
    vehicle.send("COMMAND_LONG", target_system=245, target_component=190,
                 command=Command.ARM_AUTHORIZATION_REQUEST, confirmation=0,
                 param1=1, param2=0, param3=0, param4=0, param5=0, param6=0, param7=0)  # fmt: skip
    request = received(ground, "COMMAND_LONG")
    send_command_ack(ground, request, Result.DENIED, progress=3, result_param2=0)
    ack = received(vehicle, "COMMAND_ACK")
    assert ack["command"] == mavlink.MAV_CMD_ARM_AUTHORIZATION_REQUEST
    assert ack["result"] == mavlink.MAV_RESULT_DENIED and ack["progress"] == 3
    assert (ack["target_system"], ack["target_component"]) == (1, 1)
    assert (ack.sysid, ack.compid) == (245, 190)


def test_frames_by_altitude_reference_follow_mav_frame():
    assert {int(f) for f in AMSL_FRAMES} == {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
    assert {int(f) for f in HOME_RELATIVE_FRAMES} == {
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    }
    assert {int(f) for f in TERRAIN_FRAMES} == {10, 11}
    for frame in TERRAIN_FRAMES:  # MAVLink: "AGL altitude (altitude at ground level)"
        assert "AGL" in mavlink.enums["MAV_FRAME"][int(frame)].description
    assert not (AMSL_FRAMES & HOME_RELATIVE_FRAMES or HOME_RELATIVE_FRAMES & TERRAIN_FRAMES)
    assert Frame.MISSION not in GLOBAL_FRAMES


@pytest.mark.parametrize(
    "url", ["udp:127.0.0.1:14550", "udpin:14550", "udpout:127.0.0.1:port", "tcp:host:1"]
)
def test_a_bad_link_url_is_a_one_line_value_error(url):
    with pytest.raises(ValueError, match="expected udpin:HOST:PORT or udpout:HOST:PORT"):
        open_endpoint(url, sysid=245, compid=190)


def test_udpin_listens_and_udpout_sends():
    server = open_endpoint("udpin:127.0.0.1:0", sysid=245, compid=190)
    client = open_endpoint(f"udpout:127.0.0.1:{server.local_port}", sysid=1, compid=1)
    try:
        client.send("HEARTBEAT", type=2, autopilot=12, base_mode=0, custom_mode=0,
                    system_status=3, mavlink_version=3)  # fmt: skip
        assert received(server, "HEARTBEAT").sysid == 1
    finally:
        client.close()
        server.close()

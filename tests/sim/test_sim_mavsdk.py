"""MAVSDK (native 4.x binding) flies the simulator like a PX4 over real UDP (the fixtures
are in ``conftest.py``)."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mavsdk import Autopilot
from mavsdk.plugins.action import Action
from mavsdk.plugins.failure import Failure, FailureError, FailureType, FailureUnit
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import LandedState, Telemetry

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import MavlinkEndpoint, wait_for
from sim.harness import poll_until as until

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
WAYPOINT_TOLERANCE_M = 1.0  # the vehicle passes within this of every mission waypoint


def test_connects_as_px4_with_all_health_ok(vehicle) -> None:
    sim, system = vehicle
    telemetry = Telemetry(system)
    assert system.get_system_id() == 1 + sim.instance
    assert system.has_autopilot()
    until(telemetry.health_all_ok, 10.0, "health_all_ok")
    assert system.autopilot_type() == Autopilot.PX4


def test_param_round_trip_float_and_int(vehicle) -> None:
    _, system = vehicle
    params = Param(system)
    assert params.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
    params.set_param_float("MPC_XY_CRUISE", 7.25)
    assert params.get_param_float("MPC_XY_CRUISE") == pytest.approx(7.25)
    params.set_param_int("COM_ARM_AUTH_ID", 200)  # bytewise INT32 (a denormal as float)
    assert params.get_param_int("COM_ARM_AUTH_ID") == 200


def _waypoints(path: Path) -> list[tuple[float, float, float]]:
    """(lat, lon, altitude above home) of every NAV_WAYPOINT in a .plan or QGC WPL file."""
    if path.suffix == ".plan":
        items = json.loads(path.read_text())["mission"]["items"]
        return [tuple(i["params"][4:7]) for i in items if i["command"] == 16]
    rows = [line.split("\t") for line in path.read_text().splitlines()[2:]]  # skip home
    return [(float(r[8]), float(r[9]), float(r[10])) for r in rows if r[3] == "16"]


def _without_home(imported) -> list[MissionItem]:
    """A QGC WPL file's items without line 0, the home position (QGroundControl does not
    upload it to PX4, whose feasibility check refuses a waypoint before the take-off)."""
    items = imported.mission_items[1:]
    fields = ("frame", "command", "autocontinue", "param1", "param2", "param3", "param4")
    return [
        MissionItem(
            seq=seq,
            current=int(seq == 0),
            x=i.x,
            y=i.y,
            z=i.z,
            mission_type=i.mission_type,
            **{name: getattr(i, name) for name in fields},
        )
        for seq, i in enumerate(items)
    ]


@pytest.mark.slow
@pytest.mark.parametrize(
    "mission_file",
    ["center_city_east_short_hop.plan", "center_city_east_dense_blocks.waypoints"],
)
def test_flies_imported_mission_and_lands(vehicle, mission_file) -> None:
    sim, system = vehicle
    telemetry, action, mission = Telemetry(system), Action(system), MissionRaw(system)
    plan_path = MISSIONS / mission_file
    if plan_path.suffix == ".plan":
        items = mission.import_qgroundcontrol_mission(str(plan_path)).mission_items
    else:
        items = _without_home(mission.import_mission_planner_mission(str(plan_path)))
    track: list[tuple[float, float, float]] = []
    lock = threading.Lock()

    def on_position(position, *_):
        with lock:
            track.append(
                (position.latitude_deg, position.longitude_deg, position.relative_altitude_m)
            )

    telemetry.subscribe_position(on_position)
    until(telemetry.health_all_ok, 10.0, "health_all_ok")
    mission.upload_mission(items)
    downloaded = mission.download_mission()
    assert [(i.command, i.x, i.y) for i in downloaded] == [(i.command, i.x, i.y) for i in items]
    action.arm()
    mission.start_mission()
    until(mission.is_mission_finished, 120.0, "mission finished")
    until(lambda: telemetry.landed_state() == LandedState.ON_GROUND, 60.0, "landed")
    until(lambda: not telemetry.armed(), 30.0, "auto-disarm after landing")
    frame = LocalFrame(39.9526, -75.1652, 12.0)
    with lock:
        lats, lons, relative = zip(*track, strict=True)
    points = frame.to_ned(lats, lons, frame.alt_m + np.asarray(relative))
    for lat, lon, relative_alt in _waypoints(plan_path):
        target = frame.to_ned(lat, lon, frame.alt_m + relative_alt)
        closest = min(math.dist(p, target) for p in points)
        assert closest < WAYPOINT_TOLERANCE_M, f"waypoint {lat},{lon}: closest {closest:.1f} m"
    assert sim.alive()


def _gcs_link(sim) -> MavlinkEndpoint:
    return MavlinkEndpoint(
        sim.ports["gcs_client"], ("127.0.0.1", sim.ports["gcs_vehicle"]), sysid=250, compid=190
    )


def test_failure_injection_shows_in_telemetry(vehicle) -> None:
    sim, system = vehicle
    params = Param(system)
    with _gcs_link(sim) as gcs:
        refused = Failure(system)
        with pytest.raises(FailureError, match=r"^(DISABLED|DENIED)"):  # plugin or vehicle
            refused.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 0)
        params.set_param_int("SYS_FAILURE_EN", 1)
        failure = Failure(system)  # MAVSDK reads SYS_FAILURE_EN when the plugin is created
        failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 1)
        motor_bad = wait_for(
            gcs,
            lambda m: m.name == "SYS_STATUS" and not m["onboard_control_sensors_health"] & 0x8000,
            5.0,
        )
        assert motor_bad is not None, "SYS_STATUS motor-outputs health bit not cleared"
        failure.inject(FailureUnit.SENSOR_GPS, FailureType.WRONG, 0)
        glitch = wait_for(gcs, lambda m: m.name == "ESTIMATOR_STATUS" and m["flags"] & 1024, 5.0)
        assert glitch is not None, "no ESTIMATOR_STATUS GPS_GLITCH"
        assert wait_for(gcs, lambda m: m.name == "GPS_RAW_INT" and m["fix_type"] < 3, 5.0)
        gps_bad = wait_for(
            gcs,
            lambda m: m.name == "SYS_STATUS" and not m["onboard_control_sensors_health"] & 0x20,
            5.0,
        )
        assert gps_bad is not None
    until(lambda: not Telemetry(system).health().is_global_position_ok, 5.0, "GPS unhealthy")
    assert "Failure: motor 1 degraded" in sim.log_text()


# The gust box below is the paper's (uniform) model's, worked out by hand.
@pytest.mark.parametrize("vehicle", [{"extra_args": ("--hazard-model", "uniform")}], indirect=True)
def test_wind_params_show_in_wind_cov(vehicle) -> None:
    sim, system = vehicle
    params = Param(system)
    with _gcs_link(sim) as gcs:
        params.set_param_float("SIH_WIND_N", 2.0)
        params.set_param_float("SIH_WIND_E", -3.0)
        drain_until = time.monotonic() + 0.3  # WIND_COV still in flight from before the write
        while time.monotonic() < drain_until:
            gcs.poll(0.05)
        samples = []
        deadline = time.monotonic() + 10.0
        while len(samples) < 20 and time.monotonic() < deadline:
            for m in gcs.poll(0.1):
                if m.name == "WIND_COV" and m["wind_x"] > 1.0:
                    samples.append((m["wind_x"], m["wind_y"]))
    assert len(samples) >= 20, "too few WIND_COV messages with the new wind"
    # gusts are uniform in the 3-sigma box: +-0.09 N, i.e. +-0.9 m/s at 0.1 N/(m/s) drag
    for north, east in samples:
        assert abs(north - 2.0) <= 0.9 + 1e-6 and abs(east + 3.0) <= 0.9 + 1e-6


def test_takeoff_with_nan_params_uses_mis_takeoff_alt_then_rtl(vehicle) -> None:
    _, system = vehicle
    telemetry, action, params = Telemetry(system), Action(system), Param(system)
    params.set_param_float("MIS_TAKEOFF_ALT", 12.0)
    params.set_param_float("RTL_RETURN_ALT", 20.0)
    until(telemetry.health_all_ok, 10.0, "health_all_ok")
    action.arm()
    action.takeoff()  # MAVSDK sends MAV_CMD_NAV_TAKEOFF with every param NaN
    until(lambda: abs(telemetry.position().relative_altitude_m - 12.0) < 0.8, 30.0, "12 m")
    action.return_to_launch()
    until(lambda: telemetry.position().relative_altitude_m > 19.0, 30.0, "RTL climb to 20 m")
    until(lambda: not telemetry.armed(), 90.0, "RTL landing and auto-disarm")
    home = telemetry.home()
    position = telemetry.position()
    assert (
        math.hypot(
            position.latitude_deg - home.latitude_deg, position.longitude_deg - home.longitude_deg
        )
        < 1e-5
    )

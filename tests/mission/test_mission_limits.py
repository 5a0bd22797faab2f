"""Missions beyond physical limits are refused with the limit named, before any work starts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prreach_gcs.mission import Command, Home, Mission, MissionError, MissionItem, mission_legs
from prreach_gcs.mission.plan import parse_plan

HOME = Home(39.9505, -75.1496, 10.0)
PLAN = Path(__file__).resolve().parents[2] / "missions" / "center_city_east_short_hop.plan"


def waypoint(lat=39.9520, lon=-75.1496, alt=40.0, command=Command.NAV_WAYPOINT, params=None):
    return MissionItem(command=command, params=params or (0.0, 0.0, 0.0, 0.0),
                       latitude_deg=lat, longitude_deg=lon, altitude_m=alt)  # fmt: skip


TAKEOFF = waypoint(39.9505, -75.1496, 40.0, Command.NAV_TAKEOFF)


@pytest.mark.parametrize(
    ("items", "pattern"),
    [
        ([TAKEOFF, waypoint(alt=-100.0)], r"item 1 .*altitude -100.0 m above home .*0\.\.1000 m"),
        ([waypoint(39.9505, -75.1496, 5000.0, Command.NAV_TAKEOFF)], r"item 0 .*0\.\.1000 m"),
        ([TAKEOFF, waypoint(0.0, 0.0)], r"item 1 .*km from home is over the limit of 10 km"),
        ([TAKEOFF, waypoint(89.9, -75.1496)], r"km from home is over the limit of 10 km"),
        ([TAKEOFF, waypoint(params=(1e9, 0.0, 0.0, 0.0))], r"over the limit of 2 h"),
        ([TAKEOFF, waypoint(command=Command.NAV_LOITER_TURNS, params=(1e6, 0.0, 500.0, 0.0))],
         r"over the limit of 2 h"),
        ([TAKEOFF, MissionItem(Command.DO_CHANGE_SPEED, 2, (1.0, 1e6, -1.0, 0.0))],
         r"item 1: DO_CHANGE_SPEED 1e\+06 m/s is outside the limits 0.1..30 m/s"),
        ([TAKEOFF, MissionItem(Command.DO_CHANGE_SPEED, 2, (1.0, 20.0, -1.0, 0.0)),
          *[waypoint(39.9505 + 0.02 * (i % 2)) for i in range(30)]],
         r"path is over the limit of 50 km"),
    ],
)  # fmt: skip
def test_missions_beyond_physical_limits_are_refused(items, pattern):
    with pytest.raises(MissionError, match=pattern):
        mission_legs(Mission(HOME, tuple(items), 5.0))


@pytest.mark.parametrize("speed", [1e9, 1e-6, 31.0])
def test_hover_speed_beyond_the_limits_is_refused_with_the_field(speed):
    document = json.loads(PLAN.read_text())
    document["mission"]["hoverSpeed"] = speed
    with pytest.raises(MissionError, match=r"'mission\.hoverSpeed': hoverSpeed .* 0.1..30 m/s"):
        parse_plan(json.dumps(document), source="x.plan")


def test_too_many_items_are_refused():
    with pytest.raises(MissionError, match="1001 items is over the limit of 1000"):
        Mission(HOME, tuple([TAKEOFF] * 1001), 5.0)


def test_a_mission_within_the_limits_expands():
    legs = mission_legs(Mission(HOME, (TAKEOFF, waypoint(), waypoint(alt=0.0, command=21)), 5.0))
    assert len(legs) == 3 and legs[-1].end_ned_m[2] == pytest.approx(legs[0].start_ned_m[2])


def test_a_mission_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path):
    from prreach_gcs.mission import load_mission

    with pytest.raises(MissionError, match=r"/dev/zero: over the size limit of 4 MiB"):
        load_mission("/dev/zero")  # endless: only a bounded read returns
    big = tmp_path / "big.plan"
    big.write_bytes(b" " * (4 * 2**20 + 1))
    with pytest.raises(MissionError, match=r"big\.plan: over the size limit"):
        load_mission(big)

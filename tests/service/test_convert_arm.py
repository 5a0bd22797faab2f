"""Link <-> model mission conversion, and the arm-authorisation decision."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from prreach_gcs.link.mission import MissionItem as LinkItem
from prreach_gcs.mission import read_plan
from prreach_gcs.service.arm import DeniedReason, arm_decision
from prreach_gcs.service.convert import (
    INT32_MAX,
    link_items_from_mission,
    mission_from_link_items,
)

PLAN = Path(__file__).parents[1] / "mission" / "data" / "philly_loop.plan"


def test_round_trip_through_mission_item_int():
    mission = read_plan(PLAN)
    items = link_items_from_mission(mission)
    assert [item.seq for item in items] == list(range(len(mission.items)))
    takeoff = items[0]
    assert (takeoff.x, takeoff.y) == (399560000, -751800000)  # 1e-7 degrees
    assert math.isnan(takeoff.param4)
    back = mission_from_link_items(
        list(reversed(items)), mission.home, cruise_speed_m_s=mission.cruise_speed_m_s
    )
    assert back.digest() == mission.digest()  # 1e-7 degrees hold these decimals exactly


def test_unset_coordinates_travel_as_int32_max():
    item = LinkItem(seq=0, frame=3, command=21, x=INT32_MAX, y=INT32_MAX, z=0.0)
    (land,) = mission_from_link_items([item], read_plan(PLAN).home).items
    assert math.isnan(land.latitude_deg) and not land.has_position
    (again,) = link_items_from_mission(mission_from_link_items([item], read_plan(PLAN).home))
    assert (again.x, again.y) == (INT32_MAX, INT32_MAX)


def test_mission_frame_params_are_not_scaled():
    item = LinkItem(seq=0, frame=2, command=178, param2=4.0, x=7, y=0)
    (speed,) = mission_from_link_items([item], read_plan(PLAN).home).items
    assert speed.latitude_deg == 7.0 and speed.params[1] == 4.0


SHA = "a" * 64


@pytest.mark.parametrize(
    ("kwargs", "granted", "reason", "pattern"),
    [
        ({"risk": 1e-5}, True, DeniedReason.NONE, r"within the threshold"),
        ({"risk": 1e-3}, False, DeniedReason.GENERIC, r"risk 0\.001 exceeds the threshold 0\.0001"),
        ({"risk": math.nan}, False, DeniedReason.GENERIC, r"exceeds"),
        ({"risk": 1e-5, "mission_sha256": None}, False, DeniedReason.INVALID_WAYPOINT,
         "no mission"),
        ({"risk": 1e-5, "assessed_sha256": "b" * 64}, False, DeniedReason.INVALID_WAYPOINT,
         "not assessed"),
        ({"risk": None, "assessed_sha256": None, "assessment_pending": True}, False,
         DeniedReason.TIMEOUT, "in progress"),
        ({"risk": 1e-5, "rejected_for": "reach set leaves the geofence: 1 window(s) leave it"},
         False, DeniedReason.INVALID_WAYPOINT,
         "^mission rejected: reach set leaves the geofence: 1 window"),
    ],
)  # fmt: skip
def test_arm_decision(kwargs, granted, reason, pattern):
    arguments = {"mission_sha256": SHA, "assessed_sha256": SHA, "threshold": 1e-4, **kwargs}
    decision = arm_decision(**arguments)
    assert (decision.granted, decision.reason) == (granted, reason)
    assert re.search(pattern, decision.message)

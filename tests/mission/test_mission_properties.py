"""Property-based: any mission either expands within the physical limits or is refused with
a MissionError; none slips through past a limit or fails another way (issue 12)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from prreach_gcs.mission import Command, Home, Mission, MissionError, MissionItem, mission_legs
from prreach_gcs.mission.limits import (
    MAX_DISTANCE_FROM_HOME_M,
    MAX_DURATION_S,
    MAX_HEIGHT_M,
    MAX_LENGTH_M,
    MAX_SPEED_M_S,
    MIN_SPEED_M_S,
)

HOME = Home(39.9505, -75.1496, 10.0)
NAV = [Command.NAV_WAYPOINT, Command.NAV_TAKEOFF, Command.NAV_LAND, Command.NAV_LOITER_TIME,
       Command.NAV_LOITER_TURNS, Command.NAV_RETURN_TO_LAUNCH, Command.DO_CHANGE_SPEED]  # fmt: skip
numbers = st.one_of(
    st.floats(-1e3, 1e3), st.sampled_from([0.0, -1.0, 1e9, -1e9, 1e-9, math.nan, math.inf])
)
degrees = st.one_of(st.floats(-0.05, 0.05), st.floats(-90.0, 90.0), st.just(math.nan))
items = st.builds(
    lambda command, dlat, dlon, alt, params: MissionItem(
        command=int(command),
        frame=2 if command == Command.DO_CHANGE_SPEED else 3,
        params=params,
        latitude_deg=float(np.clip(HOME.latitude_deg + dlat, -90, 90)),
        longitude_deg=float(np.clip(HOME.longitude_deg + dlon, -180, 180)),
        altitude_m=alt,
    ),
    st.sampled_from(NAV),
    degrees,
    degrees,
    numbers,
    st.tuples(numbers, numbers, numbers, numbers),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(items, max_size=12), st.floats(MIN_SPEED_M_S, MAX_SPEED_M_S))
def test_any_mission_expands_within_the_limits_or_is_refused(mission_items, speed):
    try:
        legs = mission_legs(Mission(HOME, tuple(mission_items), speed))
    except MissionError:
        return
    home = legs[0].start_ned_m if legs else None
    assert sum(leg.duration_s for leg in legs) <= MAX_DURATION_S
    assert sum(leg.length_m for leg in legs) <= MAX_LENGTH_M + 1e-6
    for leg in legs:
        assert np.all(np.isfinite(leg.end_ned_m)) and leg.duration_s > 0
        assert MIN_SPEED_M_S - 1e-9 <= leg.speed_m_s <= MAX_SPEED_M_S + 1e-9 or leg.is_hold
        assert -1e-6 <= home[2] - leg.end_ned_m[2] <= MAX_HEIGHT_M + 1e-6
        assert np.linalg.norm(leg.end_ned_m[:2] - home[:2]) <= MAX_DISTANCE_FROM_HOME_M + 1e-6

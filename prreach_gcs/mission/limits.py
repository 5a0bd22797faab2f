"""Physical limits of a multirotor mission, checked before any assessment work starts.

A mission beyond them is a typo or an attack, not a flight: a hover speed of 1e-6 m/s or a
10^9 s loiter makes millions of risk windows, a waypoint at (0, 0) seen from Philadelphia is
9,000 km away, and an altitude below home is underground.  Refusing them, with the limit
named, keeps every assessment's work and memory bounded.  The figures are generous against
real multirotors (PX4's MPC_XY_VEL_MAX is at most 20 m/s, endurance well under an hour).
"""

from __future__ import annotations

import math

from prreach_gcs.mission.errors import MissionError

__all__ = [
    "MAX_DISTANCE_FROM_HOME_M",
    "MAX_DURATION_S",
    "MAX_HEIGHT_M",
    "MAX_ITEMS",
    "MAX_LENGTH_M",
    "MAX_SPEED_M_S",
    "MIN_SPEED_M_S",
    "check_speed",
]

MIN_SPEED_M_S = 0.1
MAX_SPEED_M_S = 30.0
MAX_HEIGHT_M = 1000.0  # above home; the lowest is home itself (the ground is flat at home)
MAX_DISTANCE_FROM_HOME_M = 10_000.0  # horizontal
MAX_LENGTH_M = 50_000.0  # flown path
MAX_DURATION_S = 2 * 3600.0  # flown and held
MAX_ITEMS = 1000  # PX4's default dataman holds 500 mission items


def check_speed(speed_m_s: float, what: str = "cruise speed") -> float:
    """``speed_m_s`` if it lies within [MIN_SPEED_M_S, MAX_SPEED_M_S]; else a MissionError."""
    if not (math.isfinite(speed_m_s) and MIN_SPEED_M_S <= speed_m_s <= MAX_SPEED_M_S):
        raise MissionError(
            f"{what} {speed_m_s:g} m/s is outside the limits "
            f"{MIN_SPEED_M_S:g}..{MAX_SPEED_M_S:g} m/s"
        )
    return speed_m_s

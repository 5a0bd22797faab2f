"""A mission as a chain of constant-velocity legs in the local NED frame at home.

Each leg flies a straight segment at constant velocity (DESIGN section 4): constant velocity with
level attitude is an equilibrium trajectory of the hover model, so the engine can run reach
sets of the tracking error along it.  Holds (waypoint hold time, ``LOITER_TIME``) are legs with
zero velocity.  How commands become legs, following PX4's mission semantics:

* the vehicle starts on the ground at home (``(0, 0, 0)`` in the mission's own frame; a map's
  frame elsewhere gives home's offset in that frame, and the ground is flat at home altitude);
* ``TAKEOFF`` climbs to its altitude over its position (or straight up when it has none);
* ``WAYPOINT`` / ``SPLINE_WAYPOINT`` / ``LOITER_*`` fly to their position (an unset latitude,
  longitude or altitude keeps the current one), then hold for ``param1`` seconds where the
  command defines a hold;
* ``LOITER_TURNS`` is approximated as a hold for the time the turns would take at cruise speed,
  ``LOITER_UNLIM`` ends the expansion (the vehicle waits for the operator);
* ``LAND`` descends in one straight leg to the ground at its position (unset: straight down),
  with the ground taken flat at home altitude;
* ``RETURN_TO_LAUNCH`` flies home at the current altitude, then descends to the ground;
* ``DO_CHANGE_SPEED`` (``param2`` m/s, > 0) sets the speed of the following legs;
* other ``DO_`` / ``CONDITION_`` commands do not move the vehicle; ``DO_JUMP`` and unknown
  navigation commands raise :class:`MissionError` rather than be silently mis-flown.

Vertical and horizontal motion share the cruise speed, so a leg's duration is its length over
that speed.  Legs shorter than :data:`MIN_LEG_LENGTH_M` are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission.errors import MissionError
from prreach_gcs.mission.limits import (
    MAX_DISTANCE_FROM_HOME_M,
    MAX_DURATION_S,
    MAX_HEIGHT_M,
    MAX_LENGTH_M,
    check_speed,
)
from prreach_gcs.mission.model import Command, Mission, MissionItem, absolute_altitude_m

__all__ = ["MIN_LEG_LENGTH_M", "Leg", "mission_legs"]

MIN_LEG_LENGTH_M = 1e-3
# MAV_CMD ids below this are navigation commands (MAV_CMD_NAV_LAST = 95).
NAV_LAST = 95
HOLD_COMMANDS = frozenset({Command.NAV_WAYPOINT, Command.NAV_LOITER_TIME})
GOTO_COMMANDS = frozenset(
    {
        Command.NAV_WAYPOINT,
        Command.NAV_SPLINE_WAYPOINT,
        Command.NAV_LOITER_TIME,
        Command.NAV_LOITER_TURNS,
        Command.NAV_LOITER_UNLIM,
        Command.NAV_LOITER_TO_ALT,
    }
)


@dataclass(frozen=True, eq=False)
class Leg:
    """One constant-velocity reference segment, NED metres at home.

    ``item`` is the index of the mission item the leg belongs to; ``start_time_s`` counts from
    the start of the mission (take-off from home).
    """

    index: int
    item: int
    command: int
    start_ned_m: np.ndarray
    end_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    duration_s: float
    start_time_s: float

    @property
    def speed_m_s(self) -> float:
        return float(np.linalg.norm(self.velocity_ned_m_s))

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.end_ned_m - self.start_ned_m))

    @property
    def is_hold(self) -> bool:
        return not np.any(self.velocity_ned_m_s)

    def position_at(self, t_s: float) -> np.ndarray:
        """Reference position ``t_s`` seconds into the leg (clamped to the leg)."""
        return self.start_ned_m + self.velocity_ned_m_s * min(max(t_s, 0.0), self.duration_s)


def mission_legs(mission: Mission, frame: LocalFrame | None = None) -> tuple[Leg, ...]:
    """Expand ``mission`` into legs (see the module docstring for the command semantics)."""
    return _Expansion(mission, frame or mission.local_frame()).run()


class _Expansion:
    """The vehicle's reference position, speed and clock while walking the items."""

    def __init__(self, mission: Mission, frame: LocalFrame) -> None:
        self.mission = mission
        self.frame = frame
        home = mission.home
        self.home = frame.to_ned(home.latitude_deg, home.longitude_deg, home.altitude_m)
        self.position = self.home.copy()
        self.speed_m_s = mission.cruise_speed_m_s
        self.time_s = 0.0
        self.length_m = 0.0
        self.legs: list[Leg] = []

    def run(self) -> tuple[Leg, ...]:
        for index, item in enumerate(self.mission.items):
            if not self.step(index, item):
                break
        return tuple(self.legs)

    def step(self, index: int, item: MissionItem) -> bool:
        """Add the legs of one item; False when the expansion ends there."""
        command = item.command
        if command == Command.DO_CHANGE_SPEED:
            if math.isfinite(item.params[1]) and item.params[1] > 0:  # -1: no change (PX4)
                self.speed_m_s = check_speed(item.params[1], f"item {index}: DO_CHANGE_SPEED")
        elif command == Command.DO_JUMP:
            raise MissionError(f"item {index}: DO_JUMP (177) loops are not supported")
        elif command == Command.NAV_TAKEOFF:
            target = self.target(index, item)
            self.fly(index, item, np.array([self.position[0], self.position[1], target[2]]))
            self.fly(index, item, target)
        elif command in GOTO_COMMANDS:
            self.fly(index, item, self.target(index, item))
            self.hold(index, item, self.hold_time_s(item))
            return command != Command.NAV_LOITER_UNLIM
        elif command == Command.NAV_LAND:
            target = self.target(index, item)
            self.fly(index, item, np.array([target[0], target[1], self.home[2]]))
        elif command == Command.NAV_RETURN_TO_LAUNCH:
            self.fly(index, item, np.array([self.home[0], self.home[1], self.position[2]]))
            self.fly(index, item, self.home)
        elif command < NAV_LAST:
            raise MissionError(f"item {index}: navigation command {command} is not supported")
        return True

    def target(self, index: int, item: MissionItem) -> np.ndarray:
        """NED of the item, with unset (NaN) coordinates taken from the current position."""
        target = self.position.copy()
        if item.has_position:
            target[:2] = self.frame.to_ned(item.latitude_deg, item.longitude_deg)[:2]
        if math.isfinite(item.altitude_m):
            altitude = absolute_altitude_m(item, self.mission.home.altitude_m, index)
            target[2] = self.frame.alt_m - altitude
        return target

    def hold_time_s(self, item: MissionItem) -> float:
        if item.command in HOLD_COMMANDS:
            seconds = item.params[0]
        elif item.command == Command.NAV_LOITER_TURNS:
            radius_m = abs(item.params[2]) if math.isfinite(item.params[2]) else 0.0
            seconds = item.params[0] * 2.0 * math.pi * radius_m / self.speed_m_s
        else:
            return 0.0
        return seconds if math.isfinite(seconds) and seconds > 0 else 0.0

    def fly(self, index: int, item: MissionItem, target: np.ndarray) -> None:
        delta = target - self.position
        length = float(np.linalg.norm(delta))
        if length < MIN_LEG_LENGTH_M:
            return
        duration = length / self.speed_m_s
        self.add(index, item, target, delta / duration, duration)

    def hold(self, index: int, item: MissionItem, duration_s: float) -> None:
        if duration_s > 0:
            self.add(index, item, self.position.copy(), np.zeros(3), duration_s)

    def add(
        self,
        index: int,
        item: MissionItem,
        end: np.ndarray,
        velocity: np.ndarray,
        duration: float,
    ) -> None:
        leg = Leg(
            index=len(self.legs),
            item=index,
            command=int(item.command),
            start_ned_m=self.position.copy(),
            end_ned_m=end.copy(),
            velocity_ned_m_s=velocity,
            duration_s=duration,
            start_time_s=self.time_s,
        )
        self.check_limits(index, item, leg)
        self.legs.append(leg)
        self.position = end.copy()
        self.time_s += duration
        self.length_m += leg.length_m

    def check_limits(self, index: int, item: MissionItem, leg: Leg) -> None:
        """Refuse a leg beyond the physical limits of :mod:`prreach_gcs.mission.limits`."""
        where = f"item {index} (command {item.command})"
        height = float(self.home[2] - leg.end_ned_m[2])
        if not -1e-6 <= height <= MAX_HEIGHT_M:
            raise MissionError(
                f"{where}: altitude {height:.1f} m above home is outside the limits "
                f"0..{MAX_HEIGHT_M:g} m (home is the ground)"
            )
        distance = float(np.linalg.norm(leg.end_ned_m[:2] - self.home[:2]))
        if not distance <= MAX_DISTANCE_FROM_HOME_M:
            raise MissionError(
                f"{where}: {distance / 1e3:.1f} km from home is over the limit of "
                f"{MAX_DISTANCE_FROM_HOME_M / 1e3:g} km"
            )
        if not self.length_m + leg.length_m <= MAX_LENGTH_M:
            raise MissionError(
                f"{where}: the mission's path is over the limit of {MAX_LENGTH_M / 1e3:g} km"
            )
        if not self.time_s + leg.duration_s <= MAX_DURATION_S:
            raise MissionError(
                f"{where}: the mission lasts over the limit of {MAX_DURATION_S / 3600:g} h "
                f"({self.time_s + leg.duration_s:.3g} s)"
            )

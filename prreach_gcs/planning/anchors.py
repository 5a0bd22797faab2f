"""Which mission items a route suggestion may move, and the gaps between the fixed ones.

Fixed (never moved): take-off, landing and return-to-launch, every navigation command other
than a plain ``NAV_WAYPOINT``, a waypoint with a hold time (``param1 > 0``: something happens
there), a waypoint marked ``"prreachFixed": true`` in its ``.plan`` item
(:data:`prreach_gcs.mission.plan.FIXED_KEY`), and a waypoint followed by a ``DO_`` /
``CONDITION_`` command (which acts where the vehicle is when it is reached).  Everything else
is a *movable* waypoint.

A :class:`Gap` runs from one fixed navigation item to the next: the route through its movable
waypoints is what a suggestion replaces, with new waypoints inserted just before the gap's
closing item (after any ``DO_`` commands of the opening one, which keep acting there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Command, Mission, MissionItem, mission_legs
from prreach_gcs.mission.legs import NAV_LAST

__all__ = ["Gap", "is_movable", "mission_gaps"]


@dataclass(frozen=True)
class Gap:
    """The stretch between fixed items ``start_item`` and ``end_item``.

    ``route_ned_m`` ``(n, 3)``: the reference position after ``start_item``, after each
    movable waypoint, and where ``end_item`` takes the vehicle horizontally (its descent, for
    a landing, is not part of the gap).
    """

    start_item: int
    end_item: int
    movable: tuple[int, ...]
    route_ned_m: np.ndarray

    @property
    def route_xy(self) -> np.ndarray:
        return self.route_ned_m[:, :2]

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.route_xy, axis=0), axis=1).sum())


def is_movable(items: Sequence[MissionItem], index: int) -> bool:
    """True for a plain waypoint a suggestion may move (see the module docstring)."""
    item = items[index]
    if item.command != Command.NAV_WAYPOINT or item.fixed:
        return False
    if math.isfinite(item.params[0]) and item.params[0] > 0:
        return False
    following = items[index + 1] if index + 1 < len(items) else None
    return following is None or following.command < NAV_LAST


def mission_gaps(mission: Mission, frame: LocalFrame) -> list[Gap]:
    """The gaps between consecutive fixed navigation items that move the vehicle."""
    positions = _positions_after_items(mission, frame)
    items = mission.items
    gaps: list[Gap] = []
    start: int | None = None
    movable: list[int] = []
    for index, item in enumerate(items):
        if item.command >= NAV_LAST or positions[index] is None:
            continue  # DO_ commands stay where they are
        if is_movable(items, index):
            movable.append(index)
            continue
        if start is not None:
            end_xy = _horizontal_target(items, index, positions)
            route = [positions[start], *(positions[i] for i in movable), end_xy]
            gaps.append(Gap(start, index, tuple(movable), np.array(route)))
        start, movable = index, []
    return gaps


def _positions_after_items(mission: Mission, frame: LocalFrame) -> list[np.ndarray | None]:
    """The reference position (NED) once each item is done; None before the first leg."""
    legs = mission_legs(mission, frame)
    ends: dict[int, np.ndarray] = {leg.item: leg.end_ned_m for leg in legs}
    out: list[np.ndarray | None] = []
    current: np.ndarray | None = legs[0].start_ned_m if legs else None
    for index in range(len(mission.items)):
        current = ends.get(index, current)
        out.append(current)
    return out


def _horizontal_target(
    items: Sequence[MissionItem], index: int, positions: Sequence[np.ndarray | None]
) -> np.ndarray:
    """Where the closing item flies to at the current altitude (a landing's descent aside)."""
    before = next(p for p in reversed(positions[:index]) if p is not None)
    after = positions[index]
    if after is None:  # cannot happen after a positioned item; keeps the types honest
        return before
    if items[index].command in (Command.NAV_LAND, Command.NAV_RETURN_TO_LAUNCH):
        return np.array([after[0], after[1], before[2]])
    return after

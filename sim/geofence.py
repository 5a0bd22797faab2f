"""Geofence and rally points: decoding the FENCE / RALLY mission lists, and the breach test.

A fence is a set of inclusion and exclusion zones (polygons given vertex by vertex, each
vertex item carrying the polygon's vertex count in param1, and circles with the radius in
param1).  As in PX4's navigator, a position is inside when it lies in at least one inclusion
zone (if there are any) and in no exclusion zone; ``GF_MAX_HOR_DIST`` / ``GF_MAX_VER_DIST``
(0 = off) bound the distance from home and the height above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import MissionItem
from sim.constants import Cmd, MissionResult
from sim.params import ParamStore

__all__ = ["Fence", "FenceError", "Zone", "parse_fence", "parse_rally"]

_POLYGONS = {
    Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
    Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False,
}
_CIRCLES = {Cmd.NAV_FENCE_CIRCLE_INCLUSION: True, Cmd.NAV_FENCE_CIRCLE_EXCLUSION: False}


class FenceError(ValueError):
    """A fence or rally list that cannot be installed: the MISSION_ACK result and why."""

    def __init__(self, result: MissionResult, reason: str) -> None:
        super().__init__(reason)
        self.result = result


@dataclass(frozen=True)
class Zone:
    """One inclusion or exclusion zone in the local frame (north, east metres)."""

    inclusion: bool
    polygon: np.ndarray | None = None  # (n, 2) vertices
    center: np.ndarray | None = None
    radius_m: float = 0.0

    def contains(self, point: np.ndarray) -> bool:
        if self.polygon is None:
            assert self.center is not None
            return math.dist(point[:2], self.center) <= self.radius_m
        return _in_polygon(point[:2], self.polygon)


@dataclass(frozen=True)
class Fence:
    """The installed fence zones (empty: no polygon or circle fence)."""

    zones: tuple[Zone, ...] = ()

    def allows(self, point: np.ndarray) -> bool:
        inclusions = [z for z in self.zones if z.inclusion]
        if inclusions and not any(z.contains(point) for z in inclusions):
            return False
        return not any(z.contains(point) for z in self.zones if not z.inclusion)

    def violation(self, position: np.ndarray, params: ParamStore) -> str | None:
        """Why ``position`` (NED) breaches the fence or its distance limits, else ``None``."""
        max_distance = float(params["GF_MAX_HOR_DIST"])
        max_height = float(params["GF_MAX_VER_DIST"])
        if max_distance > 0 and math.hypot(position[0], position[1]) > max_distance:
            return "max distance"
        if max_height > 0 and -position[2] > max_height:
            return "max altitude"
        if not self.allows(position):
            return "fence"
        return None


def parse_fence(items: list[MissionItem], home: LocalFrame) -> Fence:
    """The zones of a FENCE list (raises :class:`FenceError` naming the bad item)."""
    zones: list[Zone] = []
    seq = 0
    while seq < len(items):
        item = items[seq]
        if item.command in _CIRCLES:
            if not item.param1 > 0:
                raise FenceError(MissionResult.INVALID_PARAM1, f"item {seq}: circle radius")
            zones.append(
                Zone(_CIRCLES[item.command], center=_ne(item, home), radius_m=float(item.param1))
            )
            seq += 1
        elif item.command in _POLYGONS:
            count = round(item.param1)
            group = items[seq : seq + count]
            if (
                count < 3
                or len(group) < count
                or any((v.command, round(v.param1)) != (item.command, count) for v in group)
            ):
                raise FenceError(MissionResult.INVALID_PARAM1, f"item {seq}: polygon vertices")
            vertices = np.array([_ne(v, home) for v in group])
            zones.append(Zone(_POLYGONS[item.command], polygon=vertices))
            seq += count
        elif item.command == Cmd.NAV_FENCE_RETURN_POINT:
            seq += 1
        else:
            raise FenceError(MissionResult.UNSUPPORTED, f"item {seq}: command {item.command}")
    return Fence(tuple(zones))


def parse_rally(items: list[MissionItem], home: LocalFrame) -> list[np.ndarray]:
    """Rally points (NED) of a RALLY list (raises :class:`FenceError` naming the bad item)."""
    points = []
    for seq, item in enumerate(items):
        if item.command != Cmd.NAV_RALLY_POINT:
            raise FenceError(MissionResult.UNSUPPORTED, f"item {seq}: command {item.command}")
        north, east = _ne(item, home)
        points.append(np.array([north, east, 0.0]))
    return points


def _ne(item: MissionItem, home: LocalFrame) -> np.ndarray:
    return np.asarray(home.to_ned(item.x / 1e7, item.y / 1e7)[:2], dtype=float)


def _in_polygon(point: np.ndarray, vertices: np.ndarray) -> bool:
    """Even-odd ray casting (points on an edge may count either way)."""
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside

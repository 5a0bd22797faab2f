"""Geofence and rally points in the local frame, and the breach test.

The FENCE / RALLY lists are decoded by :mod:`prreach_gcs.link.fence` and projected here.  As
in PX4's navigator, a position is inside when it lies in at least one inclusion
zone (if there are any) and in no exclusion zone; ``GF_MAX_HOR_DIST`` / ``GF_MAX_VER_DIST``
(0 = off) bound the distance from home and the height above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import FenceZone, MissionItem, decode_fence, decode_rally
from sim.params import ParamStore

__all__ = ["Fence", "Zone", "parse_fence", "parse_rally"]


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
    """The zones of a FENCE list in the local frame (FenceDecodeError naming a bad item)."""
    return Fence(tuple(_local(zone, home) for zone in decode_fence(items)))


def parse_rally(items: list[MissionItem], home: LocalFrame) -> list[np.ndarray]:
    """Rally points (NED, on the ground) of a RALLY list (FenceDecodeError if bad)."""
    return [np.array([*_ne(p.lat_deg, p.lon_deg, home), 0.0]) for p in decode_rally(items)]


def _local(zone: FenceZone, home: LocalFrame) -> Zone:
    if zone.center_deg is not None:
        return Zone(zone.inclusion, center=_ne(*zone.center_deg, home), radius_m=zone.radius_m)
    vertices = np.array([_ne(lat, lon, home) for lat, lon in zone.vertices_deg])
    return Zone(zone.inclusion, polygon=vertices)


def _ne(lat_deg: float, lon_deg: float, home: LocalFrame) -> np.ndarray:
    return np.asarray(home.to_ned(lat_deg, lon_deg)[:2], dtype=float)


def _in_polygon(point: np.ndarray, vertices: np.ndarray) -> bool:
    """Even-odd ray casting (points on an edge may count either way)."""
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside

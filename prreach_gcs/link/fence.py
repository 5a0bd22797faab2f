"""Geofence and rally lists as typed data: decoding MAV_MISSION_TYPE_FENCE / _RALLY items.

A fence list holds polygons given vertex by vertex (each vertex item carries its polygon's
vertex count in param1) and circles (radius in param1), each an inclusion or an exclusion
zone, plus an optional return point; a rally list holds rally points.  Positions stay WGS84
(degrees); callers project them into their own frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from prreach_gcs.link.ids import Command, MissionResult
from prreach_gcs.link.mission import MissionItem

__all__ = [
    "FenceDecodeError",
    "FenceZone",
    "RallyPoint",
    "decode_fence",
    "decode_rally",
]

_POLYGONS = {
    Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
    Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False,
}
_CIRCLES = {Command.NAV_FENCE_CIRCLE_INCLUSION: True, Command.NAV_FENCE_CIRCLE_EXCLUSION: False}


class FenceDecodeError(ValueError):
    """A fence or rally list that does not decode; ``result`` is the MAV_MISSION_RESULT a
    vehicle answers it with."""

    def __init__(self, result: MissionResult, reason: str) -> None:
        super().__init__(reason)
        self.result = result


@dataclass(frozen=True)
class FenceZone:
    """An inclusion or exclusion zone: a polygon (``vertices_deg``) or a circle."""

    inclusion: bool
    vertices_deg: tuple[tuple[float, float], ...] = ()  # (lat, lon) in order
    center_deg: tuple[float, float] | None = None
    radius_m: float = 0.0


@dataclass(frozen=True)
class RallyPoint:
    """A rally point: latitude, longitude (degrees) and the item's altitude in its frame."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    frame: int


def _deg(item: MissionItem) -> tuple[float, float]:
    return item.x / 1e7, item.y / 1e7


def decode_fence(items: list[MissionItem]) -> list[FenceZone]:
    """The zones of a fence list (:class:`FenceDecodeError` naming the first bad item)."""
    zones: list[FenceZone] = []
    seq = 0
    while seq < len(items):
        item = items[seq]
        if item.command in _CIRCLES:
            if not item.param1 >= 0:  # PX4 takes a zero radius (MAVSDK's "no circle")
                raise FenceDecodeError(MissionResult.INVALID_PARAM1, f"item {seq}: circle radius")
            inclusion = _CIRCLES[Command(item.command)]
            zones.append(FenceZone(inclusion, center_deg=_deg(item), radius_m=float(item.param1)))
            seq += 1
        elif item.command in _POLYGONS:
            count = round(item.param1)
            group = items[seq : seq + count]
            if (
                count < 3
                or len(group) < count
                or any((v.command, round(v.param1)) != (item.command, count) for v in group)
            ):
                raise FenceDecodeError(
                    MissionResult.INVALID_PARAM1, f"item {seq}: polygon vertices"
                )
            inclusion = _POLYGONS[Command(item.command)]
            zones.append(FenceZone(inclusion, vertices_deg=tuple(_deg(v) for v in group)))
            seq += count
        elif item.command == Command.NAV_FENCE_RETURN_POINT:
            seq += 1
        else:
            raise FenceDecodeError(MissionResult.UNSUPPORTED, f"item {seq}: command {item.command}")
    return zones


def decode_rally(items: list[MissionItem]) -> list[RallyPoint]:
    """The points of a rally list (:class:`FenceDecodeError` naming the first bad item)."""
    points = []
    for seq, item in enumerate(items):
        if item.command != Command.NAV_RALLY_POINT:
            raise FenceDecodeError(MissionResult.UNSUPPORTED, f"item {seq}: command {item.command}")
        points.append(RallyPoint(*_deg(item), float(item.z), int(item.frame)))
    return points

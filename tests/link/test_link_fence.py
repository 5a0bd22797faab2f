"""Decoding fence and rally lists into typed zones and points (no vehicle needed)."""

from __future__ import annotations

import pytest

from prreach_gcs.link import (
    FenceDecodeError,
    FenceZone,
    MissionItem,
    RallyPoint,
    decode_fence,
    decode_rally,
)


def _item(seq: int, command: int, lat: float, lon: float, param1: float = 0.0) -> MissionItem:
    return MissionItem(
        seq, 5, command, param1=param1, x=round(lat * 1e7), y=round(lon * 1e7), mission_type=1
    )


def test_polygons_circles_and_the_return_point() -> None:
    triangle = [(39.95, -75.17), (39.96, -75.17), (39.96, -75.16)]
    items = [
        *(_item(i, 5001, lat, lon, 3) for i, (lat, lon) in enumerate(triangle)),
        _item(3, 5000, 39.955, -75.165),
        _item(4, 5004, 39.952, -75.165, 25.0),
    ]
    assert decode_fence(items) == [
        FenceZone(True, vertices_deg=tuple(triangle)),
        FenceZone(False, center_deg=(39.952, -75.165), radius_m=25.0),
    ]


@pytest.mark.parametrize(
    ("items", "reason"),
    [
        ([_item(0, 5002, 39.95, -75.17, 4), _item(1, 5002, 39.96, -75.17, 4)], "polygon"),
        ([_item(0, 5001, 39.95, -75.17, 2), _item(1, 5001, 39.96, -75.17, 2)], "polygon"),
        ([_item(0, 5003, 39.95, -75.17, -1.0)], "circle radius"),
        ([_item(0, 5003, 39.95, -75.17, float("nan"))], "circle radius"),
    ],
)
def test_inconsistent_zones_are_invalid_param1(items, reason) -> None:
    with pytest.raises(FenceDecodeError, match=reason) as refused:
        decode_fence(items)
    assert refused.value.result == 6  # MAV_MISSION_INVALID_PARAM1


def test_rally_points_and_foreign_commands() -> None:
    rally = MissionItem(0, 6, 5100, x=399_530_000, y=-751_600_000, z=15.0, mission_type=2)
    assert decode_rally([rally]) == [RallyPoint(39.953, -75.16, 15.0, 6)]
    with pytest.raises(FenceDecodeError, match="command 16") as refused:
        decode_rally([MissionItem(0, 6, 16)])
    assert refused.value.result == 3  # MAV_MISSION_UNSUPPORTED
    with pytest.raises(FenceDecodeError):
        decode_fence([MissionItem(0, 6, 5100)])

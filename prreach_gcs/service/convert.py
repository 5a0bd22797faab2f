"""Missions between the model (:mod:`prreach_gcs.mission`) and MISSION_ITEM_INT on the link.

PX4 keeps home out of the mission (it comes in HOME_POSITION), so a downloaded mission is its
items plus the home the vehicle reports.  ``MISSION_ITEM_INT`` carries latitude and longitude
as integers in 1e-7 degrees, with ``INT32_MAX`` for "unset" (MAVLink's counterpart of NaN in
the float parameters); other frames carry ``param5`` / ``param6`` unscaled.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from prreach_gcs.link.ids import GLOBAL_FRAMES
from prreach_gcs.link.mission import MissionItem as LinkItem
from prreach_gcs.mission import DEFAULT_CRUISE_SPEED_M_S, Home, Mission, MissionItem

__all__ = ["INT32_MAX", "link_items_from_mission", "mission_from_link_items"]

INT32_MAX = 2**31 - 1
DEG_E7 = 1e7


def mission_from_link_items(
    items: Sequence[LinkItem],
    home: Home,
    *,
    cruise_speed_m_s: float = DEFAULT_CRUISE_SPEED_M_S,
) -> Mission:
    """The mission a vehicle reported (items in ``seq`` order, home from HOME_POSITION)."""
    ordered = sorted(items, key=lambda item: item.seq)
    return Mission(home, tuple(_from_link(item) for item in ordered), cruise_speed_m_s)


def link_items_from_mission(mission: Mission) -> list[LinkItem]:
    """MISSION_ITEM_INT payloads for an upload, numbered from 0 (PX4 has no home item)."""
    return [_to_link(seq, item) for seq, item in enumerate(mission.items)]


def _from_link(item: LinkItem) -> MissionItem:
    is_global = item.frame in GLOBAL_FRAMES
    return MissionItem(
        command=item.command,
        frame=item.frame,
        params=(item.param1, item.param2, item.param3, item.param4),
        latitude_deg=_decode(item.x, is_global),
        longitude_deg=_decode(item.y, is_global),
        altitude_m=item.z,
        autocontinue=bool(item.autocontinue),
    )


def _to_link(seq: int, item: MissionItem) -> LinkItem:
    is_global = item.frame in GLOBAL_FRAMES
    return LinkItem(
        seq=seq,
        frame=int(item.frame),
        command=int(item.command),
        autocontinue=int(item.autocontinue),
        param1=item.params[0],
        param2=item.params[1],
        param3=item.params[2],
        param4=item.params[3],
        x=_encode(item.latitude_deg, is_global),
        y=_encode(item.longitude_deg, is_global),
        z=item.altitude_m,
    )


def _decode(value: int, is_global: bool) -> float:
    if value == INT32_MAX:
        return math.nan
    return value / DEG_E7 if is_global else float(value)


def _encode(value: float, is_global: bool) -> int:
    if math.isnan(value):
        return INT32_MAX
    return round(value * DEG_E7) if is_global else round(value)

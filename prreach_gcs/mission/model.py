"""The mission model: a home position and an ordered list of MAVLink mission items.

Items mirror ``MISSION_ITEM_INT`` (command id, frame, ``param1..param4``, latitude, longitude,
altitude, autocontinue), so a mission read from a file, downloaded from a vehicle or written
back loses nothing.  Unknown commands are kept verbatim; only :mod:`prreach_gcs.mission.legs`
needs to understand them.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.inputs import MAX_MISSION_FILE_BYTES, FileTooLargeError, read_limited
from prreach_gcs.link.ids import AMSL_FRAMES, HOME_RELATIVE_FRAMES, Command, Frame
from prreach_gcs.mission.errors import MissionError, MissionFormatError
from prreach_gcs.mission.limits import MAX_ITEMS, check_speed

__all__ = [
    "DEFAULT_CRUISE_SPEED_M_S",
    "Command",
    "Frame",
    "Home",
    "Mission",
    "MissionItem",
]

# PX4's MPC_XY_CRUISE default, used when a file does not say (WPL never does).
DEFAULT_CRUISE_SPEED_M_S = 5.0


@dataclass(frozen=True)
class Home:
    """Home (launch) position: WGS84 degrees and altitude above mean sea level in metres."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def __post_init__(self) -> None:
        if not (-90.0 <= self.latitude_deg <= 90.0 and -180.0 <= self.longitude_deg <= 180.0):
            raise MissionError(
                f"home ({self.latitude_deg}, {self.longitude_deg}) is not a WGS84 position"
            )
        if not math.isfinite(self.altitude_m):
            raise MissionError(f"home altitude must be finite, got {self.altitude_m}")


@dataclass(frozen=True)
class MissionItem:
    """One mission item; NaN parameters mean "unset" as in MAVLink (PX4 takeoff, land).

    ``params`` are ``param1..param4``; latitude, longitude and altitude are ``param5..7``.
    """

    command: int
    frame: int = Frame.GLOBAL_RELATIVE_ALT
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    latitude_deg: float = 0.0
    longitude_deg: float = 0.0
    altitude_m: float = 0.0
    autocontinue: bool = True
    # Planning metadata, not flown: route suggestions never move a fixed waypoint.  The
    # vehicle never sees it, so it is not part of :meth:`Mission.digest`.
    fixed: bool = False

    @property
    def has_position(self) -> bool:
        """True when latitude and longitude are set (PX4 leaves them NaN for "here")."""
        return math.isfinite(self.latitude_deg) and math.isfinite(self.longitude_deg)

    def same_as(self, other: MissionItem) -> bool:
        """Equality that treats NaN as equal to NaN (unset stays unset through a round trip)."""
        return _canonical_item(self) == _canonical_item(other)


@dataclass(frozen=True)
class Mission:
    """A planned mission: home, ordered items and the cruise speed between waypoints."""

    home: Home
    items: tuple[MissionItem, ...] = field(default_factory=tuple)
    cruise_speed_m_s: float = DEFAULT_CRUISE_SPEED_M_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "items", tuple(self.items))
        check_speed(self.cruise_speed_m_s)
        if len(self.items) > MAX_ITEMS:
            raise MissionError(f"{len(self.items)} items is over the limit of {MAX_ITEMS}")

    def local_frame(self) -> LocalFrame:
        """The NED frame at home that legs and the engine use."""
        return LocalFrame(self.home.latitude_deg, self.home.longitude_deg, self.home.altitude_m)

    def item_ned(self, index: int, frame: LocalFrame | None = None) -> np.ndarray:
        """North, east, down (m) of item ``index``; raises for items without a usable position."""
        item = self.items[index]
        if not item.has_position:
            raise MissionError(f"item {index} (command {item.command}) has no position")
        altitude = absolute_altitude_m(item, self.home.altitude_m, index)
        return (frame or self.local_frame()).to_ned(item.latitude_deg, item.longitude_deg, altitude)

    def same_as(self, other: Mission) -> bool:
        """Content equality with NaN == NaN; the basis of :meth:`digest`."""
        return self.canonical() == other.canonical()

    def canonical(self) -> dict[str, object]:
        """A JSON-ready, order-preserving description (NaN written as ``None``)."""
        return {
            "home": [self.home.latitude_deg, self.home.longitude_deg, self.home.altitude_m],
            "cruise_speed_m_s": self.cruise_speed_m_s,
            "items": [_canonical_item(item) for item in self.items],
        }

    def digest(self) -> str:
        """sha256 of :meth:`canonical`: the same mission from a file or a vehicle hashes alike."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def absolute_altitude_m(item: MissionItem, home_altitude_m: float, index: int) -> float:
    """Item altitude above mean sea level, from its MAVLink frame."""
    if item.frame in AMSL_FRAMES:
        return item.altitude_m
    if item.frame in HOME_RELATIVE_FRAMES:
        return home_altitude_m + item.altitude_m
    # Terrain frames (MAV_FRAME: above ground level) need a terrain model we do not have;
    # reading them as above home would hide the difference wherever the ground is not flat.
    raise MissionError(
        f"item {index} (command {item.command}) uses frame {item.frame}; only global (0, 5) and "
        "relative-to-home (3, 6) altitudes are supported"
    )


def check_coordinates(
    source: str,
    index: int,
    frame: int,
    lat_deg: float,
    lon_deg: float,
    *,
    fields: tuple[str, str],
) -> None:
    """Raise :class:`MissionFormatError` for an out-of-range position in a global frame.

    ``param5..7`` are only coordinates in global frames (``MAV_FRAME_MISSION`` items use them
    for other things), and NaN means "unset", which is valid.
    """
    if frame == Frame.MISSION:
        return
    if not (math.isnan(lat_deg) or -90.0 <= lat_deg <= 90.0):
        raise MissionFormatError(
            source, f"latitude {lat_deg} out of range", item=index, field=fields[0]
        )
    if not (math.isnan(lon_deg) or -180.0 <= lon_deg <= 180.0):
        raise MissionFormatError(
            source, f"longitude {lon_deg} out of range", item=index, field=fields[1]
        )


def read_text(path: Path) -> str:
    """A mission file's text; non-UTF-8 content is a format error naming the file."""
    try:
        return read_limited(path, MAX_MISSION_FILE_BYTES).decode("utf-8")
    except UnicodeDecodeError as error:
        raise MissionFormatError(str(path), f"not UTF-8 text ({error.reason})") from error
    except FileTooLargeError:
        raise MissionFormatError(
            str(path), f"over the size limit of {MAX_MISSION_FILE_BYTES / 2**20:g} MiB"
        ) from None


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else value


def _canonical_item(item: MissionItem) -> list[object]:
    numbers = (*item.params, item.latitude_deg, item.longitude_deg, item.altitude_m)
    return [int(item.command), int(item.frame), *map(_nan_to_none, numbers), item.autocontinue]

"""QGroundControl ``.plan`` files (JSON, ``fileType: "Plan"``, mission version 2).

Only ``SimpleItem`` entries are read; complex items (surveys, corridor and structure scans) are
rejected with the item and its type named, because expanding them needs QGroundControl's
camera and pattern logic.  QGroundControl writes NaN parameters as ``null``; we do the same.
Multirotor plans fly at ``hoverSpeed`` (QGroundControl's convention), others at
``cruiseSpeed``.

A ``SimpleItem`` with ``"prreachFixed": true`` is a waypoint that route suggestions
(:mod:`prreach_gcs.planning`) must not move (a delivery point, a photo position).
QGroundControl checks the keys it knows and ignores others (as it does for the
``AMSLAltAboveTerrain`` family it writes itself), so a marked file still opens there; it drops
the mark when it saves the file again.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NoReturn

from prreach_gcs.mission.errors import MissionError, MissionFormatError
from prreach_gcs.mission.limits import check_speed
from prreach_gcs.mission.model import (
    DEFAULT_CRUISE_SPEED_M_S,
    Home,
    Mission,
    MissionItem,
    check_coordinates,
    read_text,
)

__all__ = ["FIXED_KEY", "format_plan", "parse_plan", "read_plan", "write_plan"]

FIXED_KEY = "prreachFixed"

PLAN_FILE_VERSION = 1
MISSION_VERSION = 2
FIRMWARE_PX4 = 12
VEHICLE_QUADROTOR = 2
# MAV_TYPE values of multirotors, for which QGroundControl uses hoverSpeed.
MULTIROTOR_TYPES = frozenset({2, 13, 14, 15})


def read_plan(path: str | Path) -> Mission:
    """Read a ``.plan`` file; raises :class:`MissionFormatError` naming file, item, field."""
    path = Path(path)
    text = read_text(path)
    return parse_plan(text, source=str(path))


def parse_plan(text: str, *, source: str = "<plan>") -> Mission:
    """Parse ``.plan`` JSON text; ``source`` names it in error messages."""
    try:
        document = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as error:
        raise MissionFormatError(source, f"not valid JSON ({error})") from error
    reader = _Reader(source)
    top = reader.object(document, "the file")
    if top.get("fileType") != "Plan":
        raise MissionFormatError(
            source, f'expected "Plan", got {top.get("fileType")!r}', field="fileType"
        )
    mission = reader.object(reader.key(top, "mission"), "mission", field="mission")
    version = reader.key(mission, "version", prefix="mission.")
    if version != MISSION_VERSION:
        raise MissionFormatError(
            source, f"unsupported mission version {version!r}; expected 2", field="mission.version"
        )
    home = reader.home(reader.key(mission, "plannedHomePosition", prefix="mission."))
    raw_items = reader.key(mission, "items", prefix="mission.")
    if not isinstance(raw_items, list):
        raise MissionFormatError(source, "expected a list", field="mission.items")
    items = tuple(reader.item(raw, index) for index, raw in enumerate(raw_items))
    return _build(source, home, items, reader.speed(mission))


def format_plan(mission: Mission) -> str:
    """The mission as ``.plan`` JSON that QGroundControl opens (PX4 quadrotor)."""
    items = [_format_item(index, item) for index, item in enumerate(mission.items)]
    home = mission.home
    document = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "prreach-gcs",
        "mission": {
            "cruiseSpeed": mission.cruise_speed_m_s,
            "firmwareType": FIRMWARE_PX4,
            "hoverSpeed": mission.cruise_speed_m_s,
            "items": items,
            "plannedHomePosition": [home.latitude_deg, home.longitude_deg, home.altitude_m],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": MISSION_VERSION,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": PLAN_FILE_VERSION,
    }
    return json.dumps(document, indent=4, allow_nan=False) + "\n"


def write_plan(mission: Mission, path: str | Path) -> None:
    """Write :func:`format_plan` to ``path``."""
    Path(path).write_text(format_plan(mission), encoding="utf-8")


def _format_item(index: int, item: MissionItem) -> dict[str, Any]:
    numbers = (*item.params, item.latitude_deg, item.longitude_deg, item.altitude_m)
    entry: dict[str, Any] = {
        "autoContinue": item.autocontinue,
        "command": int(item.command),
        "doJumpId": index + 1,
        "frame": int(item.frame),
        "params": [_json_number(value) for value in numbers],
        "type": "SimpleItem",
    }
    if item.fixed:
        entry[FIXED_KEY] = True
    return entry


def _json_number(value: float) -> float | None:
    return None if math.isnan(value) else value


def _build(source: str, home: Home, items: tuple[MissionItem, ...], speed: float) -> Mission:
    try:
        return Mission(home=home, items=items, cruise_speed_m_s=speed)
    except MissionError as error:
        raise MissionFormatError(source, str(error), field="mission") from error


class _Reader:
    """Field-by-field validation that knows where it is, for precise error messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, message: str, *, item: int | None = None, field: str | None = None) -> NoReturn:
        raise MissionFormatError(self.source, message, item=item, field=field)

    def object(self, value: Any, what: str, *, field: str | None = None) -> dict[str, Any]:
        if not isinstance(value, dict):
            self.fail(f"{what} must be a JSON object, got {type(value).__name__}", field=field)
        return value

    def key(self, obj: dict[str, Any], name: str, *, prefix: str = "", item: int | None = None):
        if name not in obj:
            self.fail("missing", item=item, field=prefix + name)
        return obj[name]

    def number(
        self, value: Any, *, field: str, item: int | None = None, nullable: bool = False
    ) -> float:
        if value is None and nullable:
            return math.nan
        # bool is an int in Python, but true/false in a coordinate is a corrupt file.
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(f"expected a number, got {json.dumps(value)[:40]}", item=item, field=field)
        number = float(value)
        if not math.isfinite(number):
            self.fail(f"expected a finite number, got {value}", item=item, field=field)
        return number

    def home(self, value: Any) -> Home:
        field = "mission.plannedHomePosition"
        if not isinstance(value, list) or len(value) != 3:
            self.fail("expected [latitude, longitude, altitude]", field=field)
        lat, lon, alt = (self.number(v, field=field) for v in value)
        try:
            return Home(lat, lon, alt)
        except MissionError as error:
            raise MissionFormatError(self.source, str(error), field=field) from error

    def speed(self, mission: dict[str, Any]) -> float:
        vehicle = mission.get("vehicleType", VEHICLE_QUADROTOR)
        if isinstance(vehicle, bool) or not isinstance(vehicle, int):
            self.fail(f"expected a MAV_TYPE integer, got {vehicle!r}", field="mission.vehicleType")
        name = "hoverSpeed" if vehicle in MULTIROTOR_TYPES else "cruiseSpeed"
        if name not in mission:
            return DEFAULT_CRUISE_SPEED_M_S
        speed = self.number(mission[name], field=f"mission.{name}")
        if speed <= 0:
            self.fail(f"must be positive, got {speed}", field=f"mission.{name}")
        try:
            return check_speed(speed, name)
        except MissionError as error:
            raise MissionFormatError(self.source, str(error), field=f"mission.{name}") from error

    def item(self, raw: Any, index: int) -> MissionItem:
        if not isinstance(raw, dict):
            self.fail(f"expected a JSON object, got {type(raw).__name__}", item=index)
        kind = self.key(raw, "type", item=index)
        if kind == "ComplexItem":
            self.fail(
                f"complex item {raw.get('complexItemType')!r} is not supported; "
                "convert it to waypoints in QGroundControl first",
                item=index,
                field="type",
            )
        if kind != "SimpleItem":
            self.fail(f"unknown item type {kind!r}", item=index, field="type")
        params = self.key(raw, "params", item=index)
        if not isinstance(params, list) or len(params) != 7:
            self.fail("expected a list of 7 parameters", item=index, field="params")
        values = [
            self.number(v, field=f"params[{i}]", item=index, nullable=True)
            for i, v in enumerate(params)
        ]
        autocontinue = raw.get("autoContinue", True)
        if not isinstance(autocontinue, bool):
            self.fail("expected true or false", item=index, field="autoContinue")
        fixed = raw.get(FIXED_KEY, False)
        if not isinstance(fixed, bool):
            self.fail("expected true or false", item=index, field=FIXED_KEY)
        frame = self.integer(self.key(raw, "frame", item=index), "frame", index)
        check_coordinates(
            self.source, index, frame, values[4], values[5], fields=("params[4]", "params[5]")
        )
        return MissionItem(
            command=self.integer(self.key(raw, "command", item=index), "command", index),
            frame=frame,
            params=(values[0], values[1], values[2], values[3]),
            latitude_deg=values[4],
            longitude_deg=values[5],
            altitude_m=values[6],
            autocontinue=autocontinue,
            fixed=fixed,
        )

    def integer(self, value: Any, field: str, index: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
            self.fail(f"expected an integer 0..65535, got {value!r}", item=index, field=field)
        return value

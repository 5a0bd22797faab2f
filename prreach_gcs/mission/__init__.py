"""Mission model, QGroundControl ``.plan`` / ``QGC WPL 110`` files, and legs in NED at home."""

from prreach_gcs.mission.errors import MissionError, MissionFormatError
from prreach_gcs.mission.files import (
    file_format,
    load_mission,
    parse_mission,
    read_text,
    save_mission,
)
from prreach_gcs.mission.legs import Leg, mission_legs
from prreach_gcs.mission.model import (
    DEFAULT_CRUISE_SPEED_M_S,
    Command,
    Frame,
    Home,
    Mission,
    MissionItem,
)
from prreach_gcs.mission.plan import format_plan, parse_plan, read_plan, write_plan
from prreach_gcs.mission.wpl import format_wpl, parse_wpl, read_wpl, write_wpl

__all__ = [
    "DEFAULT_CRUISE_SPEED_M_S",
    "Command",
    "Frame",
    "Home",
    "Leg",
    "Mission",
    "MissionError",
    "MissionFormatError",
    "MissionItem",
    "file_format",
    "format_plan",
    "format_wpl",
    "load_mission",
    "mission_legs",
    "parse_mission",
    "parse_plan",
    "parse_wpl",
    "read_plan",
    "read_text",
    "read_wpl",
    "save_mission",
    "write_plan",
    "write_wpl",
]

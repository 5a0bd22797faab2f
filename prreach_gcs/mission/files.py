"""Read or write a mission file whatever its format (``.plan`` JSON or ``QGC WPL 110``)."""

from __future__ import annotations

from pathlib import Path

from prreach_gcs.mission.model import DEFAULT_CRUISE_SPEED_M_S, Mission, read_text
from prreach_gcs.mission.plan import format_plan, parse_plan
from prreach_gcs.mission.wpl import format_wpl, parse_wpl

__all__ = ["file_format", "load_mission", "parse_mission", "read_text", "save_mission"]


def file_format(text: str) -> str:
    """``"wpl"`` for QGC WPL text, ``"plan"`` otherwise (JSON); formats are told by content."""
    return "wpl" if text.lstrip().startswith("QGC WPL") else "plan"


def parse_mission(
    text: str,
    *,
    source: str = "<mission>",
    cruise_speed_m_s: float = DEFAULT_CRUISE_SPEED_M_S,
) -> Mission:
    """Parse either format, recognised by content (``cruise_speed_m_s`` applies to WPL only)."""
    if file_format(text) == "wpl":
        return parse_wpl(text, source=source, cruise_speed_m_s=cruise_speed_m_s)
    return parse_plan(text, source=source)


def load_mission(
    path: str | Path, *, cruise_speed_m_s: float = DEFAULT_CRUISE_SPEED_M_S
) -> Mission:
    """Read a ``.plan`` or WPL file; raises :class:`MissionFormatError` when malformed."""
    path = Path(path)
    text = read_text(path)
    return parse_mission(text, source=str(path), cruise_speed_m_s=cruise_speed_m_s)


def save_mission(mission: Mission, path: str | Path) -> None:
    """Write WPL for ``.txt`` / ``.waypoints`` / ``.mission`` names, ``.plan`` JSON otherwise."""
    path = Path(path)
    is_wpl = path.suffix.lower() in {".txt", ".waypoints", ".mission"}
    path.write_text(format_wpl(mission) if is_wpl else format_plan(mission), encoding="utf-8")

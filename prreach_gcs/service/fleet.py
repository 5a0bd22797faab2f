"""The live fleet as the API sees it: what each linked vehicle is doing, and the safe controls.

:class:`Fleet` is what the HTTP layer needs from the links, so the API never touches a
:class:`~prreach_gcs.service.vehicle.VehicleSession` (or pymavlink) itself.  ``serve --mavlink
none`` runs with no fleet: vehicles are then known only from the database.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from prreach_gcs.service.contingencies import Action, CommandedContingency
from prreach_gcs.service.server import GroundService
from prreach_gcs.service.vehicle import VehicleSession

__all__ = ["Fleet", "GroundFleet", "LiveState", "px4_mode_name"]

# PX4 custom_mode = sub_mode << 24 | main_mode << 16 (px4_custom_mode.h).
PX4_MAIN_MODES = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
}
PX4_AUTO_MODES = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
}


def px4_mode_name(custom_mode: int) -> str:
    """``"AUTO.MISSION"``, ``"POSCTL"``, ... or ``"UNKNOWN(n)"`` for PX4's ``custom_mode``."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    name = PX4_MAIN_MODES.get(main, f"UNKNOWN({main})")
    if main == 4:
        name += "." + PX4_AUTO_MODES.get(sub, f"UNKNOWN({sub})")
    return name


@dataclass(frozen=True)
class LiveState:
    """One linked vehicle now."""

    connected: bool
    armed: bool
    mode: str | None
    position_wgs84: tuple[float, float, float] | None  # lat deg, lon deg, alt m
    hazards: tuple[str, ...]
    arm_threshold: float
    assessing: bool


class Fleet(Protocol):
    def live(self, vehicle_id: int) -> LiveState | None:
        """The vehicle's state, or ``None`` when no link of this process serves it."""

    def set_arm_threshold(self, vehicle_id: int, threshold: float) -> bool:
        """Gate arming at ``threshold``; ``False`` when no link serves the vehicle."""

    def reassess(self, vehicle_id: int) -> bool:
        """Assess the vehicle's current mission again; ``False`` when no link serves it."""

    def command_contingency(self, vehicle_id: int, action: Action) -> CommandedContingency | None:
        """Command ``action`` (:class:`ContingencyError` when it cannot be); ``None`` when no
        link serves the vehicle."""

    def responding(self) -> bool:
        """Whether a hazard response is under way (work that can wait gives way to it)."""


class GroundFleet:
    """The :class:`Fleet` of a running :class:`GroundService`."""

    def __init__(self, service: GroundService) -> None:
        self.service = service

    def _session(self, vehicle_id: int) -> VehicleSession | None:
        sessions = self.service.live_sessions()
        return next((s for s in sessions if s.vehicle_id == vehicle_id), None)

    def responding(self) -> bool:
        return self.service.responses.active

    def live(self, vehicle_id: int) -> LiveState | None:
        session = self._session(vehicle_id)
        if session is None:
            return None
        mode = session.custom_mode
        return LiveState(
            connected=session.connected,
            armed=session.armed,
            mode=None if mode is None else px4_mode_name(mode),
            position_wgs84=session.position_wgs84(),
            hazards=tuple(sorted(cause.value for cause in session.detector.active)),
            arm_threshold=session.arm_threshold,
            assessing=session.assessing,
        )

    def set_arm_threshold(self, vehicle_id: int, threshold: float) -> bool:
        session = self._session(vehicle_id)
        if session is None:
            return False
        session.arm_threshold = threshold
        return True

    def reassess(self, vehicle_id: int) -> bool:
        session = self._session(vehicle_id)
        if session is None:
            return False
        session.reassess()
        return True

    def command_contingency(self, vehicle_id: int, action: Action) -> CommandedContingency | None:
        session = self._session(vehicle_id)
        return None if session is None else session.command_contingency(action)

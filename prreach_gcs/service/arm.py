"""Arm authorisation (PX4's COM_ARM_AUTH, MAV_CMD_ARM_AUTHORIZATION_REQUEST): the decision.

Arming is granted only for the mission the vehicle holds now, assessed, not rejected for a
reason of its own (its reach set leaves the map's data or the geofence), and within the
service's current threshold (so lowering the threshold takes effect without a new
assessment).  Denials carry a ``MAV_ARM_AUTH_DENIED_REASON`` for the COMMAND_ACK and a
sentence for the operator.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

__all__ = ["ArmDecision", "DeniedReason", "arm_decision"]


class DeniedReason(IntEnum):
    """``MAV_ARM_AUTH_DENIED_REASON``."""

    GENERIC = 0
    NONE = 1
    INVALID_WAYPOINT = 2
    TIMEOUT = 3
    AIRSPACE_IN_USE = 4
    BAD_WEATHER = 5


@dataclass(frozen=True)
class ArmDecision:
    granted: bool
    reason: DeniedReason
    message: str


def arm_decision(
    *,
    mission_sha256: str | None,
    assessed_sha256: str | None,
    risk: float | None,
    threshold: float,
    assessment_pending: bool = False,
    rejected_for: str | None = None,
) -> ArmDecision:
    """Grant or deny arming for the vehicle's current mission.

    ``mission_sha256`` is the digest of the mission on the vehicle now, ``assessed_sha256`` and
    ``risk`` those of its latest assessment (``None`` when there is none), ``rejected_for``
    the reason that assessment is reject whatever the risk (``None``: none).
    """
    if mission_sha256 is None:
        return ArmDecision(False, DeniedReason.INVALID_WAYPOINT, "no mission on the vehicle")
    if assessed_sha256 != mission_sha256 or risk is None:
        if assessment_pending:
            # TIMEOUT tells the operator to retry shortly rather than to change anything.
            return ArmDecision(False, DeniedReason.TIMEOUT, "mission assessment in progress")
        return ArmDecision(False, DeniedReason.INVALID_WAYPOINT, "mission not assessed")
    if rejected_for is not None:
        return ArmDecision(
            False, DeniedReason.INVALID_WAYPOINT, f"mission rejected: {rejected_for}"
        )
    if not risk <= threshold:  # also denies NaN
        return ArmDecision(
            False,
            DeniedReason.GENERIC,
            f"mission risk {risk:.3g} exceeds the threshold {threshold:.3g}",
        )
    return ArmDecision(
        True, DeniedReason.NONE, f"mission risk {risk:.3g} within the threshold {threshold:.3g}"
    )

"""Plain telemetry samples the hazard detectors read, one per MAVLink message they use.

The link layer (or a test) builds these from ``SYS_STATUS``, ``ESTIMATOR_STATUS``,
``GPS_RAW_INT``, ``WIND_COV`` and ``STATUSTEXT``; nothing here knows pymavlink.  ``time_s``
is the monotonic receive time; ``None`` lets the detector read its own clock.
"""

from __future__ import annotations

from dataclasses import dataclass

from prreach_gcs.link.endpoint import Message

__all__ = [
    "ESTIMATOR_GPS_GLITCH",
    "SENSOR_GPS",
    "SENSOR_MOTOR_OUTPUTS",
    "EstimatorStatus",
    "GpsRawInt",
    "StatusText",
    "SysStatus",
    "Telemetry",
    "WindCov",
    "sample_from_message",
]

# MAV_SYS_STATUS_SENSOR bits.
SENSOR_GPS = 0x20
SENSOR_MOTOR_OUTPUTS = 0x8000
# ESTIMATOR_STATUS_FLAGS.
ESTIMATOR_GPS_GLITCH = 0x400
# GPS_RAW_INT.eph when unknown.
EPH_UNKNOWN = 65535


@dataclass(frozen=True)
class SysStatus:
    """``onboard_control_sensors_present / _enabled / _health`` bit masks."""

    present: int
    enabled: int
    health: int
    time_s: float | None = None

    def unhealthy(self, sensor: int) -> bool | None:
        """True when ``sensor`` is present and enabled but not healthy; None when unknown."""
        if not (self.present & sensor and self.enabled & sensor):
            return None
        return not self.health & sensor


@dataclass(frozen=True)
class EstimatorStatus:
    """``ESTIMATOR_STATUS.flags`` (``ESTIMATOR_STATUS_FLAGS``)."""

    flags: int
    time_s: float | None = None


@dataclass(frozen=True)
class GpsRawInt:
    """``GPS_RAW_INT``: fix type (``GPS_FIX_TYPE``), satellites and ``eph`` (HDOP * 100)."""

    fix_type: int
    satellites_visible: int = 255
    eph: int = EPH_UNKNOWN
    time_s: float | None = None


@dataclass(frozen=True)
class WindCov:
    """``WIND_COV`` wind velocity (m/s, NED; NaN when the estimator has none)."""

    wind_x: float
    wind_y: float
    wind_z: float = 0.0
    time_s: float | None = None


@dataclass(frozen=True)
class StatusText:
    """``STATUSTEXT``: severity (``MAV_SEVERITY``, 0 emergency .. 7 debug) and text."""

    severity: int
    text: str
    time_s: float | None = None


Telemetry = SysStatus | EstimatorStatus | GpsRawInt | WindCov | StatusText


def sample_from_message(message: Message, time_s: float | None = None) -> Telemetry | None:
    """The detector's sample for a decoded MAVLink message, or None for other messages."""
    fields = message.fields
    name = message.name
    if name == "SYS_STATUS":
        return SysStatus(
            fields["onboard_control_sensors_present"],
            fields["onboard_control_sensors_enabled"],
            fields["onboard_control_sensors_health"],
            time_s,
        )
    if name == "ESTIMATOR_STATUS":
        return EstimatorStatus(fields["flags"], time_s)
    if name == "GPS_RAW_INT":
        return GpsRawInt(fields["fix_type"], fields["satellites_visible"], fields["eph"], time_s)
    if name == "WIND_COV":
        return WindCov(fields["wind_x"], fields["wind_y"], fields["wind_z"], time_s)
    if name == "STATUSTEXT":
        text = fields["text"]
        if isinstance(text, bytes):  # pymavlink hands back bytes for char arrays at times
            text = text.decode("utf-8", "replace")
        return StatusText(fields["severity"], text.rstrip("\x00"), time_s)
    return None

"""Typed telemetry samples: decoded MAVLink messages in SI units, for the service to read.

:func:`sample_from_message` builds the hazard detector's samples from ``SYS_STATUS``,
``ESTIMATOR_STATUS``, ``GPS_RAW_INT``, ``WIND_COV`` and ``STATUSTEXT`` (``time_s`` is the
monotonic receive time; ``None`` lets the detector read its own clock).  :func:`home_position`,
:func:`local_position` and :func:`is_armed` decode the vehicle state the session tracks, so
that no raw field (degE7, millimetres, mode bits) leaves the link.
"""

from __future__ import annotations

from dataclasses import dataclass

from prreach_gcs.link.endpoint import Message
from prreach_gcs.link.ids import EstimatorFlag, ModeFlag, Sensor

__all__ = [
    "ESTIMATOR_GPS_GLITCH",
    "SENSOR_GPS",
    "SENSOR_MOTOR_OUTPUTS",
    "EstimatorStatus",
    "GpsRawInt",
    "HomePosition",
    "LocalPosition",
    "StatusText",
    "SysStatus",
    "Telemetry",
    "WindCov",
    "home_position",
    "is_armed",
    "local_position",
    "sample_from_message",
]

SENSOR_GPS = Sensor.GPS
SENSOR_MOTOR_OUTPUTS = Sensor.MOTOR_OUTPUTS
ESTIMATOR_GPS_GLITCH = EstimatorFlag.GPS_GLITCH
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


@dataclass(frozen=True)
class HomePosition:
    """``HOME_POSITION``: WGS84 degrees and metres above mean sea level."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float


@dataclass(frozen=True)
class LocalPosition:
    """``LOCAL_POSITION_NED``: position (m) and velocity (m/s) from the vehicle's origin."""

    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]


def home_position(message: Message) -> HomePosition:
    """Decode a ``HOME_POSITION`` (degE7 and millimetres on the wire)."""
    return HomePosition(
        message["latitude"] / 1e7, message["longitude"] / 1e7, message["altitude"] / 1e3
    )


def local_position(message: Message) -> LocalPosition:
    """Decode a ``LOCAL_POSITION_NED``."""
    position = (float(message["x"]), float(message["y"]), float(message["z"]))
    velocity = (float(message["vx"]), float(message["vy"]), float(message["vz"]))
    return LocalPosition(position, velocity)


def is_armed(heartbeat: Message) -> bool:
    """Whether a ``HEARTBEAT`` says the vehicle is armed (``MAV_MODE_FLAG_SAFETY_ARMED``)."""
    return bool(heartbeat["base_mode"] & ModeFlag.SAFETY_ARMED)

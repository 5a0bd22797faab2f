"""MAVLink and PX4 numbers the simulator uses.

The MAVLink ones are :mod:`prreach_gcs.link.ids` (pymavlink's values), re-exported under the
names the simulator's modules use; PX4's own (``px4_custom_mode.h``) are defined here.
"""

from __future__ import annotations

from enum import IntEnum

from prreach_gcs.link.ids import (
    ARM_FORCE_MAGIC,
    BATTERY_FUNCTION_ALL,
    BATTERY_TYPE_LIPO,
    BatteryCharge,
    Command,
    EstimatorFlag,
    FailureType,
    FailureUnit,
    Frame,
    LandedState,
    MavAutopilot,
    MavState,
    MavType,
    MissionResult,
    MissionState,
    ModeFlag,
    Result,
    Sensor,
    Severity,
)

__all__ = [
    "ALL_SENSORS",
    "ARM_FORCE_MAGIC",
    "CAPABILITIES",
    "ESTIMATOR_GPS_GLITCH",
    "ESTIMATOR_HEALTHY",
    "FAILURE_TYPE_OK",
    "FAILURE_UNIT_GPS",
    "FAILURE_UNIT_MOTOR",
    "MAV_AUTOPILOT_PX4",
    "MAV_BATTERY_FUNCTION_ALL",
    "MAV_BATTERY_TYPE_LIPO",
    "MAV_MODE_FLAG_AUTO_ENABLED",
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_GUIDED_ENABLED",
    "MAV_MODE_FLAG_MANUAL_INPUT_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "MAV_MODE_FLAG_STABILIZE_ENABLED",
    "MAV_SEVERITY_CRITICAL",
    "MAV_SEVERITY_EMERGENCY",
    "MAV_SEVERITY_INFO",
    "MAV_SEVERITY_WARNING",
    "MAV_STATE_ACTIVE",
    "MAV_STATE_STANDBY",
    "MAV_TYPE_QUADROTOR",
    "POSCTL_ORBIT",
    "AutoMode",
    "BatteryCharge",
    "Cmd",
    "Frame",
    "LandedState",
    "MainMode",
    "MissionResult",
    "MissionState",
    "Result",
    "Sensor",
]

MAV_TYPE_QUADROTOR = MavType.QUADROTOR
MAV_AUTOPILOT_PX4 = MavAutopilot.PX4
MAV_STATE_STANDBY = MavState.STANDBY
MAV_STATE_ACTIVE = MavState.ACTIVE

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = ModeFlag.CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_AUTO_ENABLED = ModeFlag.AUTO_ENABLED
MAV_MODE_FLAG_GUIDED_ENABLED = ModeFlag.GUIDED_ENABLED
MAV_MODE_FLAG_STABILIZE_ENABLED = ModeFlag.STABILIZE_ENABLED
MAV_MODE_FLAG_SAFETY_ARMED = ModeFlag.SAFETY_ARMED
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = ModeFlag.MANUAL_INPUT_ENABLED

# AUTOPILOT_VERSION capabilities (MAV_PROTOCOL_CAPABILITY) we honestly implement.
CAP_PARAM_FLOAT = 2
CAP_MISSION_INT = 4
CAP_COMMAND_INT = 8
CAP_PARAM_ENCODE_BYTEWISE = 16
CAP_MAVLINK2 = 8192
CAP_MISSION_FENCE = 65536
CAP_MISSION_RALLY = 131072
CAPABILITIES = (
    CAP_PARAM_FLOAT
    | CAP_MISSION_INT
    | CAP_COMMAND_INT
    | CAP_PARAM_ENCODE_BYTEWISE
    | CAP_MAVLINK2
    | CAP_MISSION_FENCE
    | CAP_MISSION_RALLY
)


class Cmd(IntEnum):
    """The MAV_CMD values the simulator handles (others are answered UNSUPPORTED)."""

    NAV_WAYPOINT = Command.NAV_WAYPOINT
    NAV_LOITER_TIME = Command.NAV_LOITER_TIME
    NAV_RETURN_TO_LAUNCH = Command.NAV_RETURN_TO_LAUNCH
    NAV_LAND = Command.NAV_LAND
    NAV_TAKEOFF = Command.NAV_TAKEOFF
    DO_ORBIT = Command.DO_ORBIT
    DO_SET_MODE = Command.DO_SET_MODE
    DO_CHANGE_SPEED = Command.DO_CHANGE_SPEED
    DO_CHANGE_ALTITUDE = Command.DO_CHANGE_ALTITUDE
    DO_REPOSITION = Command.DO_REPOSITION
    DO_SET_MISSION_CURRENT = Command.DO_SET_MISSION_CURRENT
    PREFLIGHT_CALIBRATION = Command.PREFLIGHT_CALIBRATION
    MISSION_START = Command.MISSION_START
    COMPONENT_ARM_DISARM = Command.COMPONENT_ARM_DISARM
    GET_HOME_POSITION = Command.GET_HOME_POSITION
    INJECT_FAILURE = Command.INJECT_FAILURE
    SET_MESSAGE_INTERVAL = Command.SET_MESSAGE_INTERVAL
    REQUEST_MESSAGE = Command.REQUEST_MESSAGE
    REQUEST_AUTOPILOT_CAPABILITIES = Command.REQUEST_AUTOPILOT_CAPABILITIES
    ARM_AUTHORIZATION_REQUEST = Command.ARM_AUTHORIZATION_REQUEST


class MainMode(IntEnum):
    """PX4 main modes (custom_mode bits 16..23)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


POSCTL_ORBIT = 1  # PX4's POSCTL sub-mode of the orbit flight task


class AutoMode(IntEnum):
    """PX4 AUTO sub-modes (custom_mode bits 24..31)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


ALL_SENSORS = sum(int(s) for s in Sensor)

# ESTIMATOR_STATUS flags: every solution flag the simulated estimator claims when healthy.
ESTIMATOR_HEALTHY = sum(int(f) for f in EstimatorFlag if f is not EstimatorFlag.GPS_GLITCH)
ESTIMATOR_GPS_GLITCH = EstimatorFlag.GPS_GLITCH

FAILURE_UNIT_GPS = FailureUnit.SENSOR_GPS
FAILURE_UNIT_MOTOR = FailureUnit.SYSTEM_MOTOR
FAILURE_TYPE_OK = FailureType.OK

MAV_SEVERITY_EMERGENCY = Severity.EMERGENCY
MAV_SEVERITY_CRITICAL = Severity.CRITICAL
MAV_SEVERITY_WARNING = Severity.WARNING
MAV_SEVERITY_INFO = Severity.INFO

MAV_BATTERY_FUNCTION_ALL = BATTERY_FUNCTION_ALL
MAV_BATTERY_TYPE_LIPO = BATTERY_TYPE_LIPO

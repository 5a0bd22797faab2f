"""MAVLink ids the product speaks: commands, frames, results, states and bit masks.

One table for the ground station, the mission files and the simulator.  The values are
pymavlink's (``common.xml``); the enums name the subset we use, so that a typo is an
``AttributeError`` and not a silent wrong number.
"""

from __future__ import annotations

from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "AMSL_FRAMES",
    "ARM_FORCE_MAGIC",
    "GLOBAL_FRAMES",
    "HOME_RELATIVE_FRAMES",
    "TERRAIN_FRAMES",
    "Command",
    "EstimatorFlag",
    "FailureType",
    "FailureUnit",
    "Frame",
    "LandedState",
    "MavAutopilot",
    "MavState",
    "MavType",
    "MissionResult",
    "MissionState",
    "ModeFlag",
    "Result",
    "Sensor",
    "Severity",
]


class Command(IntEnum):
    """MAV_CMD."""

    NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
    NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
    NAV_LOITER_TURNS = mavlink.MAV_CMD_NAV_LOITER_TURNS
    NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
    NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    NAV_LAND = mavlink.MAV_CMD_NAV_LAND
    NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
    NAV_LOITER_TO_ALT = mavlink.MAV_CMD_NAV_LOITER_TO_ALT
    NAV_SPLINE_WAYPOINT = mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT
    DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
    DO_JUMP = mavlink.MAV_CMD_DO_JUMP
    DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
    DO_SET_MISSION_CURRENT = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
    MISSION_START = mavlink.MAV_CMD_MISSION_START
    COMPONENT_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    GET_HOME_POSITION = mavlink.MAV_CMD_GET_HOME_POSITION
    INJECT_FAILURE = mavlink.MAV_CMD_INJECT_FAILURE
    SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE
    REQUEST_AUTOPILOT_CAPABILITIES = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
    ARM_AUTHORIZATION_REQUEST = mavlink.MAV_CMD_ARM_AUTHORIZATION_REQUEST


class MavType(IntEnum):
    """MAV_TYPE of HEARTBEAT.type."""

    QUADROTOR = mavlink.MAV_TYPE_QUADROTOR
    GCS = mavlink.MAV_TYPE_GCS


class MavAutopilot(IntEnum):
    """MAV_AUTOPILOT of HEARTBEAT.autopilot (INVALID: not a flight controller)."""

    PX4 = mavlink.MAV_AUTOPILOT_PX4
    INVALID = mavlink.MAV_AUTOPILOT_INVALID


class MavState(IntEnum):
    """MAV_STATE of HEARTBEAT.system_status."""

    STANDBY = mavlink.MAV_STATE_STANDBY
    ACTIVE = mavlink.MAV_STATE_ACTIVE


class Frame(IntEnum):
    """MAV_FRAME of a mission item (the altitude reference is in the name)."""

    GLOBAL = mavlink.MAV_FRAME_GLOBAL  # altitude above mean sea level
    MISSION = mavlink.MAV_FRAME_MISSION  # no position (DO_ commands)
    GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # above the home position
    GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
    GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT  # above ground level (AGL)
    GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT


# MAV_FRAME by altitude reference.  Terrain frames are above the ground under the vehicle,
# neither above sea level nor above home: only a terrain model turns them into either.
AMSL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_INT})
HOME_RELATIVE_FRAMES = frozenset({Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT})
TERRAIN_FRAMES = frozenset({Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT})
# Frames whose x, y are latitude and longitude (degE7 in MISSION_ITEM_INT).
GLOBAL_FRAMES = AMSL_FRAMES | HOME_RELATIVE_FRAMES | TERRAIN_FRAMES


class Result(IntEnum):
    """MAV_RESULT."""

    ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = mavlink.MAV_RESULT_DENIED
    UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
    FAILED = mavlink.MAV_RESULT_FAILED
    IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT."""

    ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
    ERROR = mavlink.MAV_MISSION_ERROR
    UNSUPPORTED_FRAME = mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
    INVALID_PARAM5_X = mavlink.MAV_MISSION_INVALID_PARAM5_X
    INVALID_PARAM6_Y = mavlink.MAV_MISSION_INVALID_PARAM6_Y
    INVALID_PARAM7 = mavlink.MAV_MISSION_INVALID_PARAM7
    INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
    OPERATION_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED


class MissionState(IntEnum):
    """MISSION_STATE (MISSION_CURRENT.mission_state)."""

    NO_MISSION = mavlink.MISSION_STATE_NO_MISSION
    NOT_STARTED = mavlink.MISSION_STATE_NOT_STARTED
    ACTIVE = mavlink.MISSION_STATE_ACTIVE
    PAUSED = mavlink.MISSION_STATE_PAUSED
    COMPLETE = mavlink.MISSION_STATE_COMPLETE


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
    IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
    TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
    LANDING = mavlink.MAV_LANDED_STATE_LANDING


class ModeFlag(IntEnum):
    """MAV_MODE_FLAG bits of HEARTBEAT.base_mode."""

    CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    AUTO_ENABLED = mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    GUIDED_ENABLED = mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    STABILIZE_ENABLED = mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


class Sensor(IntEnum):
    """MAV_SYS_STATUS_SENSOR bits (SYS_STATUS.onboard_control_sensors_*)."""

    GYRO = mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    ACCEL = mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    MAG = mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    ABS_PRESSURE = mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
    ANGULAR_RATE_CONTROL = mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    ATTITUDE_STABILIZATION = mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    YAW_POSITION = mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    Z_ALTITUDE_CONTROL = mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    XY_POSITION_CONTROL = mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    MOTOR_OUTPUTS = mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    AHRS = mavlink.MAV_SYS_STATUS_AHRS
    BATTERY = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    PREARM_CHECK = mavlink.MAV_SYS_STATUS_PREARM_CHECK


class EstimatorFlag(IntEnum):
    """ESTIMATOR_STATUS_FLAGS bits."""

    ATTITUDE = mavlink.ESTIMATOR_ATTITUDE
    VELOCITY_HORIZ = mavlink.ESTIMATOR_VELOCITY_HORIZ
    VELOCITY_VERT = mavlink.ESTIMATOR_VELOCITY_VERT
    POS_HORIZ_REL = mavlink.ESTIMATOR_POS_HORIZ_REL
    POS_HORIZ_ABS = mavlink.ESTIMATOR_POS_HORIZ_ABS
    POS_VERT_ABS = mavlink.ESTIMATOR_POS_VERT_ABS
    POS_VERT_AGL = mavlink.ESTIMATOR_POS_VERT_AGL
    PRED_POS_HORIZ_REL = mavlink.ESTIMATOR_PRED_POS_HORIZ_REL
    PRED_POS_HORIZ_ABS = mavlink.ESTIMATOR_PRED_POS_HORIZ_ABS
    GPS_GLITCH = mavlink.ESTIMATOR_GPS_GLITCH


class Severity(IntEnum):
    """MAV_SEVERITY of STATUSTEXT (0 emergency .. 7 debug)."""

    CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
    INFO = mavlink.MAV_SEVERITY_INFO


class FailureUnit(IntEnum):
    """FAILURE_UNIT of MAV_CMD_INJECT_FAILURE."""

    SENSOR_GPS = mavlink.FAILURE_UNIT_SENSOR_GPS
    SYSTEM_MOTOR = mavlink.FAILURE_UNIT_SYSTEM_MOTOR


class FailureType(IntEnum):
    """FAILURE_TYPE of MAV_CMD_INJECT_FAILURE."""

    OK = mavlink.FAILURE_TYPE_OK
    WRONG = mavlink.FAILURE_TYPE_WRONG


# MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming past the checks (PX4, ArduPilot).
ARM_FORCE_MAGIC = 21196

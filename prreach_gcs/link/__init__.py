"""MAVLink link: the only package that imports pymavlink.

A UDP endpoint with plain-data messages, a router for concurrent consumers, and the ground
side of the mission, parameter and gain-set protocols.
"""

from prreach_gcs.link.commands import CommandAck, CommandClient, send_command_ack, wait_for
from prreach_gcs.link.endpoint import (
    PX4_UNSIGNED_MESSAGES,
    MavlinkEndpoint,
    Message,
    Transport,
    message_id,
    open_endpoint,
    px4_accepts_unsigned,
)
from prreach_gcs.link.errors import LinkError, LinkTimeoutError, ProtocolError
from prreach_gcs.link.fence import (
    FenceDecodeError,
    FenceZone,
    RallyPoint,
    decode_fence,
    decode_rally,
)
from prreach_gcs.link.gains import (
    GAIN_ID_PARAM,
    GAIN_SHAPE,
    GainStatus,
    GainUploadResult,
    gain_param_name,
    upload_gain_set,
)
from prreach_gcs.link.mission import MissionClient, MissionItem, MissionType
from prreach_gcs.link.params import (
    Param,
    ParamClient,
    ParamType,
    decode_param_value,
    encode_param_value,
    float32,
)
from prreach_gcs.link.router import Channel, LinkRouter
from prreach_gcs.link.signing import SigningKeyError, load_signing_key

__all__ = [
    "GAIN_ID_PARAM",
    "GAIN_SHAPE",
    "PX4_UNSIGNED_MESSAGES",
    "Channel",
    "CommandAck",
    "CommandClient",
    "FenceDecodeError",
    "FenceZone",
    "GainStatus",
    "GainUploadResult",
    "LinkError",
    "LinkRouter",
    "LinkTimeoutError",
    "MavlinkEndpoint",
    "Message",
    "MissionClient",
    "MissionItem",
    "MissionType",
    "Param",
    "ParamClient",
    "ParamType",
    "ProtocolError",
    "RallyPoint",
    "SigningKeyError",
    "Transport",
    "decode_fence",
    "decode_param_value",
    "decode_rally",
    "encode_param_value",
    "float32",
    "gain_param_name",
    "load_signing_key",
    "message_id",
    "open_endpoint",
    "px4_accepts_unsigned",
    "send_command_ack",
    "upload_gain_set",
    "wait_for",
]

"""MAVLink 2 extension fields that pymavlink 2.4.50's ``common`` dialect lacks.

PX4 reports a checksum of its stored mission in ``MISSION_CURRENT.mission_id`` (and the
fence and rally ones beside it) and in ``MISSION_ACK.opaque_id`` after an upload: how a
ground station notices a mission replaced by anyone, with the same item count or not.
Extension fields follow the base fields on the wire and are covered by the CRC, so an older
codec decodes such a frame and ignores them; here they are read from the payload and written
by subclasses of pymavlink's message classes.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["EXTENDED_CLASSES", "extension_fields"]

# name -> (base payload size, extension names, their struct format)
_EXTENSIONS: dict[str, tuple[int, tuple[str, ...], str]] = {
    "MISSION_CURRENT": (6, ("mission_id", "fence_id", "rally_points_id"), "<III"),
    "MISSION_ACK": (4, ("opaque_id",), "<I"),  # after its own extension, mission_type
}
_HEADER_V2 = 10


def _extended(base: type[Any], names: tuple[str, ...], layout: str) -> type[Any]:
    class Extended(base):  # type: ignore[misc]
        def __init__(self, **fields: Any) -> None:
            self._extension_values = tuple(int(fields.pop(n, 0)) for n in names)
            super().__init__(**fields)
            for name, value in zip(names, self._extension_values, strict=True):
                setattr(self, name, value)

        def _pack(
            self, mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False
        ) -> bytes:
            extra = struct.pack(layout, *self._extension_values)
            packed: bytes = super()._pack(mav, crc_extra, payload + extra, force_mavlink1)
            return packed

    Extended.__name__ = f"{base.__name__}_extended"
    return Extended


EXTENDED_CLASSES: dict[str, type[Any]] = {
    "MISSION_CURRENT": _extended(
        mavlink.MAVLink_mission_current_message, *_EXTENSIONS["MISSION_CURRENT"][1:]
    ),
    "MISSION_ACK": _extended(mavlink.MAVLink_mission_ack_message, *_EXTENSIONS["MISSION_ACK"][1:]),
}


def extension_fields(raw: Any) -> dict[str, int]:
    """The extension fields a decoded frame carried (zero-filled as MAVLink 2 trims them)."""
    spec = _EXTENSIONS.get(raw.get_type())
    msgbuf = raw.get_msgbuf()
    if spec is None or msgbuf is None or msgbuf[0] != mavlink.PROTOCOL_MARKER_V2:
        return {}
    offset, names, layout = spec
    payload = bytes(msgbuf[_HEADER_V2 : _HEADER_V2 + raw.get_header().mlen])
    size = struct.calcsize(layout)
    extra = payload[offset : offset + size].ljust(size, b"\0")
    return dict(zip(names, struct.unpack(layout, extra), strict=True))

"""A UDP MAVLink endpoint with its own socket, and plain-data messages.

pymavlink's ``udpin:`` connections only answer peers that wrote first, while PX4 sends
unsolicited from its bound port to a fixed remote port.  :class:`MavlinkEndpoint` therefore
owns a UDP socket (bind local, ``sendto`` remote) and uses pymavlink only as a codec
(``MAVLink.parse_buffer`` and ``pack``).  Messages cross this module's boundary as
:class:`Message` (name, ids, a dict of fields, whether it was signed), so pymavlink's
generated dialect never leaks into callers.

MAVLink 2 signing: with ``signing_key`` set, outgoing frames are signed and incoming frames
are checked.  Unsigned or badly signed frames are still delivered with ``signed=False`` so the
caller decides what to accept (the simulator refuses unsigned commands and gain writes on a
signed link, and accepts telemetry requests).
"""

from __future__ import annotations

import functools
import logging
import select
import socket
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["MAVLINK_EPOCH_UNIX_S", "MavlinkEndpoint", "Message", "Transport"]

log = logging.getLogger(__name__)

MAVLINK_EPOCH_UNIX_S = 1_420_070_400  # signing timestamps count 10 us ticks from 2015-01-01
_CLASSES = {cls.msgname: cls for cls in mavlink.mavlink_map.values()}
_MAX_DATAGRAM = 65_535


@dataclass(frozen=True)
class Message:
    """One decoded MAVLink message as plain data.

    ``fields`` maps field names to ints, floats, strings or lists, as in the MAVLink XML.
    """

    name: str
    msg_id: int
    sysid: int
    compid: int
    fields: dict[str, Any] = field(default_factory=dict)
    signed: bool = False

    def __getitem__(self, key: str) -> Any:
        return self.fields[key]

    def get(self, key: str, default: Any = None) -> Any:
        return self.fields.get(key, default)


class Transport(Protocol):
    """What the protocol clients need: send by name, poll for decoded messages."""

    def send(self, name: str, **fields: Any) -> None: ...

    def poll(self, timeout_s: float) -> list[Message]: ...

    def unread(self, messages: list[Message]) -> None:
        """Give back messages a consumer looked at but did not use (next poll returns them)."""
        ...


def message_id(name: str) -> int:
    """The numeric id of a message name (``"HEARTBEAT"`` -> 0); KeyError if unknown."""
    return int(_CLASSES[name].id)


@functools.cache
def _char_fields(cls: Any) -> frozenset[str]:
    return frozenset(n for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True) if t == "char")


def _to_wire(cls: Any, fields: dict[str, Any]) -> dict[str, Any]:
    """Encode ``str`` values of ``char`` fields as bytes, as pymavlink's constructors expect."""
    chars = _char_fields(cls)
    if not chars:
        return fields
    return {
        key: value.encode("ascii", errors="replace")
        if key in chars and isinstance(value, str)
        else value
        for key, value in fields.items()
    }


class MavlinkEndpoint:
    """A MAVLink peer on one UDP socket.

    Parameters
    ----------
    local_port
        UDP port to bind (``0`` for an ephemeral port).
    remote
        ``(host, port)`` to send to.  ``None`` replies to the last peer heard from (as a
        ground station listening on 14550 does); nothing is sent before a peer is heard.
    sysid, compid
        Our system and component id, stamped on every frame.
    signing_key
        32-byte MAVLink 2 signing key, or ``None`` for an unsigned link.
    local_host
        Address to bind; ``127.0.0.1`` keeps simulator links off the network.
    """

    def __init__(
        self,
        local_port: int,
        remote: tuple[str, int] | None,
        *,
        sysid: int,
        compid: int,
        signing_key: bytes | None = None,
        local_host: str = "127.0.0.1",
    ) -> None:
        if not (1 <= sysid <= 255 and 0 <= compid <= 255):
            raise ValueError(f"MAVLink system id must be 1..255 and component id 0..255, got "
                             f"{sysid}, {compid}")  # fmt: skip
        for port in (local_port, *(() if remote is None else (remote[1],))):
            if not 0 <= port <= 65535:
                raise ValueError(f"UDP port {port} is outside 0..65535")
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((local_host, local_port))
        except OSError as error:
            self._sock.close()
            raise OSError(error.errno, f"cannot bind udp {local_host}:{local_port}: "
                          f"{error.strerror}") from error  # fmt: skip
        self._sock.setblocking(False)
        self.remote = remote
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._mav.robust_parsing = True
        self.signing = signing_key is not None
        if signing_key is not None:
            self._setup_signing(signing_key)
        self.sent = 0
        self.received = 0
        self.bad_frames = 0
        self._unread: list[Message] = []

    def _setup_signing(self, key: bytes) -> None:
        if len(key) != 32:
            raise ValueError(f"MAVLink signing key must be 32 bytes, got {len(key)}")
        signing = self._mav.signing
        signing.secret_key = key
        signing.sign_outgoing = True
        signing.timestamp = int((time.time() - MAVLINK_EPOCH_UNIX_S) * 100_000)
        # Deliver unsigned frames flagged ``signed=False``; the application decides.
        signing.allow_unsigned_callback = lambda _mav, _msg_id: True

    @property
    def local_port(self) -> int:
        return int(self._sock.getsockname()[1])

    def fileno(self) -> int:
        return self._sock.fileno()

    def encode(self, name: str, **fields: Any) -> bytes:
        """One packed frame for message ``name`` (e.g. ``"HEARTBEAT"``) with ``fields``."""
        cls = _CLASSES[name]
        return bytes(cls(**_to_wire(cls, fields)).pack(self._mav))

    def send(self, name: str, **fields: Any) -> None:
        """Encode and send one message to the remote (dropped if no remote is known yet)."""
        self.send_bytes(self.encode(name, **fields))

    def send_bytes(self, frame: bytes) -> None:
        if self.remote is None:
            return
        try:
            self._sock.sendto(frame, self.remote)
            self.sent += 1
        except OSError as error:  # nobody listening (ICMP refused) or buffer full: UDP drops
            log.debug("sendto %s failed: %s", self.remote, error)

    def poll(self, timeout_s: float = 0.0) -> list[Message]:
        """Messages from every datagram waiting now (waits up to ``timeout_s`` for the first)."""
        if self._unread:
            messages, self._unread = self._unread, []
            return messages + self._drain()
        if timeout_s > 0:
            ready, _, _ = select.select([self._sock], [], [], timeout_s)
            if not ready:
                return []
        return self._drain()

    def unread(self, messages: list[Message]) -> None:
        self._unread = list(messages) + self._unread

    def _drain(self) -> list[Message]:
        messages: list[Message] = []
        while True:
            try:
                data, peer = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return messages
            except OSError:  # ICMP port unreachable from an earlier sendto
                continue
            if self.remote is None:
                self.remote = peer
            messages.extend(self.decode(data))

    def decode(self, data: bytes) -> list[Message]:
        """Parse one datagram; malformed frames are counted and skipped, never raised."""
        self._forget_partial_frame()
        try:
            parsed = self._mav.parse_buffer(data) or []
        except Exception as error:  # the codec must not take the caller down on hostile input
            log.debug("unparseable datagram (%d bytes): %s", len(data), error)
            self.bad_frames += 1
            return []
        out: list[Message] = []
        for raw in parsed:
            if raw.get_type() == "BAD_DATA" or raw.get_type().startswith("UNKNOWN"):
                self.bad_frames += 1
                continue
            fields = raw.to_dict()
            fields.pop("mavpackettype", None)
            out.append(
                Message(
                    name=raw.get_type(),
                    msg_id=int(raw.get_msgId()),
                    sysid=int(raw.get_srcSystem()),
                    compid=int(raw.get_srcComponent()),
                    fields=fields,
                    signed=bool(getattr(raw, "_signed", False)),
                )
            )
        self.received += len(out)
        return out

    def _forget_partial_frame(self) -> None:
        # A UDP datagram carries whole frames.  pymavlink's parser is a byte stream and
        # keeps a truncated frame's header across calls, so one hostile datagram claiming a
        # long payload would swallow the next few real frames; start each datagram clean.
        mav = self._mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> MavlinkEndpoint:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

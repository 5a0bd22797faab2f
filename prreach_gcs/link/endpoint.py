"""A UDP MAVLink endpoint with its own socket, and plain-data messages.

pymavlink's ``udpin:`` connections only answer peers that wrote first, while PX4 sends
unsolicited from its bound port to a fixed remote port.  :class:`MavlinkEndpoint` therefore
owns a UDP socket (bind local, ``sendto`` remote) and uses pymavlink only as a codec
(``MAVLink.parse_buffer`` and ``pack``).  Messages cross this module's boundary as
:class:`Message` (name, ids, a dict of fields, whether it was signed), so pymavlink's
generated dialect never leaks into callers.

MAVLink 2 signing: with ``signing_key`` set, outgoing frames are signed and incoming frames
are checked.  ``accept_unsigned(msg_id)`` decides which unsigned or badly signed frames are
delivered at all (the ground service takes only what PX4 itself takes unsigned,
:data:`PX4_UNSIGNED_MESSAGES`); without it they are delivered with ``signed=False`` and the
caller decides (the simulator, which logs what it refuses).  A link whose peer signs with
another key, or signs while we have none, says so once in the log.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import logging
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from prreach_gcs.link.extensions import EXTENDED_CLASSES, extension_fields

__all__ = [
    "MAVLINK_EPOCH_UNIX_S",
    "PX4_UNSIGNED_MESSAGES",
    "MavlinkEndpoint",
    "Message",
    "Transport",
    "open_endpoint",
    "px4_accepts_unsigned",
]

log = logging.getLogger(__name__)

MAVLINK_EPOCH_UNIX_S = 1_420_070_400  # signing timestamps count 10 us ticks from 2015-01-01
_CLASSES = {cls.msgname: cls for cls in mavlink.mavlink_map.values()}
_MAX_DATAGRAM = 65_535
_SIGNED_FLAG = 0x01  # MAVLINK_IFLAG_SIGNED
# What PX4 accepts unsigned on a link that requires signing (mavlink_sign_control.cpp,
# ``unsigned_messages``): RADIO_STATUS, ADSB_VEHICLE, COLLISION.  Not HEARTBEAT.
PX4_UNSIGNED_MESSAGES = frozenset({109, 246, 247})


def px4_accepts_unsigned(msg_id: int) -> bool:
    return msg_id in PX4_UNSIGNED_MESSAGES


class _MAVLink(mavlink.MAVLink):  # type: ignore[misc]  # pymavlink has no stubs
    """pymavlink's codec with the signature checked before the timestamp is recorded.

    pymavlink 2.4 stores a new stream's timestamp before it compares the signature, so a few
    forged frames with a timestamp far in the future make every genuine frame of that stream
    "old" and drop it.  Here a frame moves no timestamp unless its signature verifies.
    """

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        digest = hashlib.sha256(bytes(signing.secret_key) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return False
        low, high = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return False  # a replay
        if last is None and timestamp + 6_000_000 < signing.timestamp:
            return False  # a new stream more than a minute behind us
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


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
    signed: bool = False  # carried a signature that verified with the link's key
    carried_signature: bool = False  # carried one at all (valid or not)
    peer: tuple[str, int] | None = None  # the UDP address it came from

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
        ``(host, port)`` to send to.  ``None`` replies to the first peer heard from (as a
        ground station listening on 14550 does); nothing is sent before a peer is known.
    sysid, compid
        Our system and component id, stamped on every frame.
    signing_key
        32-byte MAVLink 2 signing key, or ``None`` for an unsigned link.
    local_host
        Address to bind; ``127.0.0.1`` keeps simulator links off the network.
    accept_unsigned
        With a key: which message ids are delivered unsigned (or badly signed); ``None``
        delivers every frame, flagged ``signed=False`` when it did not verify.
    learn_remote
        With ``remote=None``: take the first sender as the remote.  ``False`` leaves that to
        the caller (the ground service sets it from the vehicle's heartbeats, so a stray
        datagram cannot capture the link).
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
        accept_unsigned: Callable[[int], bool] | None = None,
        learn_remote: bool = True,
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
        self.learn_remote = learn_remote
        self._mav = _MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._mav.robust_parsing = True
        self.signing = signing_key is not None
        if signing_key is not None:
            self._setup_signing(signing_key, accept_unsigned)
        self.sent = 0
        self.received = 0
        self.bad_frames = 0
        self._unread: list[Message] = []
        self._warned_signatures = False

    def _setup_signing(self, key: bytes, accept: Callable[[int], bool] | None) -> None:
        if len(key) != 32:
            raise ValueError(f"MAVLink signing key must be 32 bytes, got {len(key)}")
        signing = self._mav.signing
        signing.secret_key = key
        signing.sign_outgoing = True
        signing.timestamp = int((time.time() - MAVLINK_EPOCH_UNIX_S) * 100_000)
        if accept is None:  # deliver every frame, flagged ``signed=False``: the caller decides
            signing.allow_unsigned_callback = lambda _mav, _msg_id: True
        else:
            signing.allow_unsigned_callback = lambda _mav, msg_id: accept(msg_id)

    @property
    def rejected_unsigned(self) -> int:
        """Frames dropped for a missing or bad signature (with ``accept_unsigned``)."""
        return int(self._mav.signing.reject_count)

    @property
    def local_port(self) -> int:
        return int(self._sock.getsockname()[1])

    def fileno(self) -> int:
        return self._sock.fileno()

    def encode(self, name: str, **fields: Any) -> bytes:
        """One packed frame for message ``name`` (e.g. ``"HEARTBEAT"``) with ``fields``."""
        cls = _CLASSES[name]
        if name in EXTENDED_CLASSES:
            cls = EXTENDED_CLASSES[name]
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
            if self.remote is None and self.learn_remote:
                self.remote = peer
            messages.extend(self.decode(data, peer))

    def decode(self, data: bytes, peer: tuple[str, int] | None = None) -> list[Message]:
        """Parse one datagram; malformed frames are counted and skipped, never raised."""
        self._forget_partial_frame()
        try:
            parsed = self._mav.parse_buffer(data) or []
        except Exception as error:  # the codec must not take the caller down on hostile input
            log.debug("unparseable datagram (%d bytes): %s", len(data), error)
            self.bad_frames += 1
            return []
        self._warn_about_signatures(parsed)
        out: list[Message] = []
        for raw in parsed:
            if raw.get_type() == "BAD_DATA" or raw.get_type().startswith("UNKNOWN"):
                self.bad_frames += 1
                continue
            fields = raw.to_dict()
            fields.pop("mavpackettype", None)
            fields.update(extension_fields(raw))
            out.append(
                Message(
                    name=raw.get_type(),
                    msg_id=int(raw.get_msgId()),
                    sysid=int(raw.get_srcSystem()),
                    compid=int(raw.get_srcComponent()),
                    fields=fields,
                    signed=bool(getattr(raw, "_signed", False)),
                    carried_signature=bool(raw._header.incompat_flags & _SIGNED_FLAG),
                    peer=peer,
                )
            )
        self.received += len(out)
        return out

    def _warn_about_signatures(self, parsed: list[Any]) -> None:
        """Once per link: the peer signs but we have no key, or its signatures do not verify."""
        if self._warned_signatures:
            return
        signing = self._mav.signing
        if self.signing and signing.badsig_count:
            log.warning(
                "udp :%d: frames carry signatures that do not verify with this link's signing "
                "key (a wrong key?)",
                self.local_port,
            )
            self._warned_signatures = True
        elif not self.signing and any(
            raw.get_type() != "BAD_DATA" and raw._header.incompat_flags & _SIGNED_FLAG
            for raw in parsed
        ):
            log.warning(
                "udp :%d: the peer signs its frames but this link has no signing key; its "
                "commands and parameter writes will be refused",
                self.local_port,
            )
            self._warned_signatures = True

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


def open_endpoint(
    url: str, *, sysid: int, compid: int, signing_key: bytes | None = None
) -> MavlinkEndpoint:
    """An endpoint for ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``.

    A ``udpin`` endpoint learns no remote by itself: the ground service sets it from the
    vehicle's heartbeats.  With ``signing_key`` it signs everything it sends and delivers only
    frames whose signature verifies, and what PX4 itself accepts unsigned.
    """
    scheme, _, address = url.partition(":")
    host, _, port_text = address.rpartition(":")
    if scheme not in ("udpin", "udpout") or not host or not port_text.isdigit():
        raise ValueError(f"MAVLink URL {url!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    port, lowest = int(port_text), 0 if scheme == "udpin" else 1  # udpin port 0: ephemeral
    if not lowest <= port <= 65535:
        raise ValueError(f"MAVLink URL {url!r}: port {port} is outside {lowest}..65535")
    signing: dict[str, Any] = {
        "signing_key": signing_key,
        "accept_unsigned": None if signing_key is None else px4_accepts_unsigned,
    }
    if scheme == "udpin":
        return MavlinkEndpoint(
            port, None, sysid=sysid, compid=compid, local_host=host, learn_remote=False, **signing
        )
    return MavlinkEndpoint(
        0, (host, port), sysid=sysid, compid=compid, local_host="0.0.0.0", **signing
    )

"""Parameter protocol: PX4's value encoding and a ground-side client.

PX4 carries integer parameters *bytewise* in PARAM_VALUE's float field (the int32 bit
pattern reinterpreted as a float32), not as a numeric cast; REAL32 values travel as they are.
:func:`encode_param_value` / :func:`decode_param_value` implement that for both ends.
"""

from __future__ import annotations

import functools
import math
import struct
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import IntEnum

from prreach_gcs.link.client import LinkClient
from prreach_gcs.link.commands import wait_for
from prreach_gcs.link.endpoint import Message
from prreach_gcs.link.errors import LinkTimeoutError, ProtocolError

__all__ = [
    "PIPELINE_WINDOW",
    "Param",
    "ParamClient",
    "ParamType",
    "decode_param_value",
    "encode_param_value",
    "float32",
]


# Requests in flight at once in :meth:`ParamClient.set_many` and :meth:`~ParamClient.read_back`.
# PX4 answers every PARAM_SET and PARAM_REQUEST_READ at once, in order (mavlink_parameters.cpp
# calls send_param from the receive handler), but an answer that does not fit its TX buffer
# is dropped, not queued; 16 answers are ~600 bytes, well inside it even on a serial radio.
PIPELINE_WINDOW = 16


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values used by PX4."""

    UINT8 = 1
    INT8 = 2
    UINT16 = 3
    INT16 = 4
    UINT32 = 5
    INT32 = 6
    REAL32 = 9


_INT_FORMATS = {
    ParamType.UINT8: "<B",
    ParamType.INT8: "<b",
    ParamType.UINT16: "<H",
    ParamType.INT16: "<h",
    ParamType.UINT32: "<I",
    ParamType.INT32: "<i",
}


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (what the wire can carry)."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def encode_param_value(value: float, param_type: ParamType | int) -> float:
    """The float to put in PARAM_VALUE / PARAM_SET for ``value`` of ``param_type``."""
    kind = ParamType(param_type)
    if kind is ParamType.REAL32:
        return float32(value)
    packed = struct.pack(_INT_FORMATS[kind], int(value)).ljust(4, b"\x00")
    return float(struct.unpack("<f", packed)[0])


def decode_param_value(raw: float, param_type: ParamType | int) -> float | int:
    """Inverse of :func:`encode_param_value`; REAL32 may be NaN or infinite."""
    kind = ParamType(param_type)
    if kind is ParamType.REAL32:
        return float(raw)
    fmt = _INT_FORMATS[kind]
    size = struct.calcsize(fmt)
    return int(struct.unpack(fmt, struct.pack("<f", raw)[:size])[0])


@dataclass(frozen=True)
class Param:
    """A parameter as the vehicle reported it."""

    name: str
    value: float | int
    param_type: ParamType
    index: int = -1
    count: int = 0

    @classmethod
    def from_message(cls, message: Message) -> Param:
        kind = ParamType(int(message["param_type"]))
        return cls(
            name=str(message["param_id"]),
            value=decode_param_value(float(message["param_value"]), kind),
            param_type=kind,
            index=int(message["param_index"]),
            count=int(message["param_count"]),
        )


def same_value(a: float | int, b: float | int) -> bool:
    """Equality on the wire's precision; NaN equals NaN (an echo of NaN is still an echo)."""
    if isinstance(a, int) and isinstance(b, int):
        return a == b
    fa, fb = float32(float(a)), float32(float(b))
    return fa == fb or (math.isnan(fa) and math.isnan(fb))


class ParamClient(LinkClient):
    """Read and write parameters of one vehicle component, confirming by PARAM_VALUE echo.

    Parameters
    ----------
    transport
        Where to send and receive (a :class:`~prreach_gcs.link.endpoint.MavlinkEndpoint`).
    target_system, target_component
        The vehicle's ids.
    timeout_s
        How long to wait for an answer before re-sending.
    retries
        Re-sends after the first attempt before :class:`LinkTimeoutError`.
    clock
        Monotonic clock in seconds (injected for tests).
    """

    default_timeout_s = 0.5
    default_retries = 5

    def get(self, name: str) -> Param:
        """Read one parameter (PARAM_REQUEST_READ by name)."""
        return self._exchange(
            functools.partial(self._send_read, name),
            lambda p: p.name == name,
            f"PARAM_REQUEST_READ {name}",
        )

    def set(self, name: str, value: float | int, param_type: ParamType | int) -> Param:
        """Write one parameter; returns the vehicle's echo (its value may differ if refused)."""
        return self._exchange(
            functools.partial(self._send_set, name, value, ParamType(param_type)),
            lambda p: p.name == name,
            f"PARAM_SET {name}={value!r}",
        )

    def set_many(
        self,
        values: Mapping[str, tuple[float | int, ParamType | int]],
        *,
        window: int = PIPELINE_WINDOW,
    ) -> dict[str, Param]:
        """Write several parameters, up to ``window`` PARAM_SETs in flight; returns the echoes.

        An echo counts only if it carries the value sent (on the wire's precision); an echo
        with another value may be a stale or duplicated frame, so that write is sent again at
        once.  :class:`ProtocolError` if the vehicle keeps echoing another value,
        :class:`LinkTimeoutError` if it never answers, each after ``retries`` re-sends.
        """
        sends = {
            name: functools.partial(self._send_set, name, value, ParamType(kind))
            for name, (value, kind) in values.items()
        }
        return self._pipeline(
            sends, lambda p: same_value(p.value, values[p.name][0]), window, "PARAM_SET"
        )

    def read_back(
        self, expected: Mapping[str, float | int], *, window: int = PIPELINE_WINDOW
    ) -> dict[str, Param]:
        """Read several parameters, up to ``window`` PARAM_REQUEST_READs in flight, until each
        reads its expected value; errors as :meth:`set_many` (a reply with another value may
        be stale, so that one is read again)."""
        return self._pipeline(
            {name: functools.partial(self._send_read, name) for name in expected},
            lambda p: same_value(p.value, expected[p.name]),
            window,
            "PARAM_REQUEST_READ",
        )

    def get_all(self, *, quiet_s: float = 1.0) -> dict[str, Param]:
        """All parameters (PARAM_REQUEST_LIST), re-reading by index any that were lost."""
        params: dict[int, Param] = {}
        self._link.send(
            "PARAM_REQUEST_LIST", target_system=self.target[0], target_component=self.target[1]
        )
        count = self._collect(params, quiet_s)
        for attempt in range(self.retries + 1):
            missing = [i for i in range(count) if i not in params]
            if count and not missing:
                return {p.name: p for p in params.values()}
            if attempt == self.retries:
                break
            for index in missing:
                self._link.send(
                    "PARAM_REQUEST_READ",
                    target_system=self.target[0],
                    target_component=self.target[1],
                    param_id="",
                    param_index=index,
                )
            count = max(count, self._collect(params, self.timeout_s))
        raise LinkTimeoutError(f"PARAM_REQUEST_LIST: {len(params)} of {count} parameters received")

    def _collect(self, params: dict[int, Param], quiet_s: float) -> int:
        """Gather PARAM_VALUEs until none arrives for ``quiet_s``; returns the reported count."""
        count = max((p.count for p in params.values()), default=0)
        deadline = self._clock() + quiet_s
        while (remaining := deadline - self._clock()) > 0:
            for message in self._link.poll(remaining):
                if self._is_param_value(message):
                    param = Param.from_message(message)
                    params[param.index] = param
                    count = max(count, param.count)
                    deadline = self._clock() + quiet_s
        return count

    def _send_read(self, name: str) -> None:
        self._link.send(
            "PARAM_REQUEST_READ",
            target_system=self.target[0],
            target_component=self.target[1],
            param_id=name,
            param_index=-1,
        )

    def _send_set(self, name: str, value: float | int, kind: ParamType) -> None:
        self._link.send(
            "PARAM_SET",
            target_system=self.target[0],
            target_component=self.target[1],
            param_id=name,
            param_value=encode_param_value(value, kind),
            param_type=int(kind),
        )

    def _is_param_value(self, message: Message) -> bool:
        return message.name == "PARAM_VALUE" and message.sysid == self.target[0]

    def _exchange(
        self, send: Callable[[], None], matches: Callable[[Param], bool], what: str
    ) -> Param:
        def wanted(message: Message) -> bool:
            return self._is_param_value(message) and matches(Param.from_message(message))

        for _attempt in range(self.retries + 1):
            send()
            reply = wait_for(self._link, wanted, self.timeout_s, clock=self._clock)
            if reply is not None:
                return Param.from_message(reply)
        raise LinkTimeoutError(
            f"{what}: no PARAM_VALUE from {self.target} after {self.retries + 1} attempts "
            f"of {self.timeout_s} s"
        )

    def _pipeline(
        self,
        sends: Mapping[str, Callable[[], None]],
        accepts: Callable[[Param], bool],
        window: int,
        what: str,
    ) -> dict[str, Param]:
        """Run one request per name, ``window`` in flight, until each has an accepted reply.

        A request is sent again after ``timeout_s`` without a reply, and at once after a reply
        that is not accepted; after ``retries`` re-sends the whole call fails.
        """
        if window < 1:
            raise ValueError(f"window must be at least 1, got {window}")
        queued = deque(sends)
        in_flight = _InFlight(self.retries + 1, self.timeout_s, what)
        done: dict[str, Param] = {}
        while queued or in_flight:
            while queued and len(in_flight) < window:
                name = queued.popleft()
                in_flight.sent(name, self._clock())
                sends[name]()
            for name in in_flight.due(self._clock()):
                in_flight.sent(name, self._clock())
                sends[name]()
            batch = self._link.poll(max(in_flight.next_due_s() - self._clock(), 0.0))
            for index, message in enumerate(batch):
                if not self._is_param_value(message):
                    continue
                param = Param.from_message(message)
                if param.name not in in_flight:
                    continue
                if accepts(param):
                    in_flight.answered(param.name)
                    done[param.name] = param
                else:  # stale, duplicated or refused: ask again (counts as an attempt)
                    in_flight.refused(param, self._clock())
                    sends[param.name]()
                if not queued and not in_flight:
                    self._link.unread(batch[index + 1 :])
                    break
        return done


class _InFlight:
    """The requests of a :meth:`ParamClient._pipeline` awaiting their reply."""

    def __init__(self, attempts: int, timeout_s: float, what: str) -> None:
        self._max_attempts, self._timeout_s, self._what = attempts, timeout_s, what
        self._sent_at: dict[str, float] = {}
        self._attempts: dict[str, int] = {}
        self._refused: dict[str, Param] = {}  # the last reply that was not accepted

    def __len__(self) -> int:
        return len(self._sent_at)

    def __contains__(self, name: str) -> bool:
        return name in self._sent_at

    def sent(self, name: str, now_s: float) -> None:
        """Record a (re-)send of ``name``; raises once its attempts are used up."""
        attempts = self._attempts.get(name, 0) + 1
        if attempts > self._max_attempts:
            raise self._failure(name)
        self._attempts[name], self._sent_at[name] = attempts, now_s

    def refused(self, reply: Param, now_s: float) -> None:
        self._refused[reply.name] = reply
        self.sent(reply.name, now_s)

    def answered(self, name: str) -> None:
        del self._sent_at[name]

    def due(self, now_s: float) -> list[str]:
        """Names sent ``timeout_s`` ago or more without an accepted reply."""
        return [n for n, at in self._sent_at.items() if now_s - at >= self._timeout_s]

    def next_due_s(self) -> float:
        return min(self._sent_at.values()) + self._timeout_s

    def _failure(self, name: str) -> Exception:
        tries = f"after {self._max_attempts} attempts of {self._timeout_s} s"
        if name in self._refused:
            value = self._refused[name].value
            return ProtocolError(f"{self._what} {name}: the vehicle answered {value!r} {tries}")
        return LinkTimeoutError(f"{self._what} {name}: no PARAM_VALUE {tries}")

"""Commands (COMMAND_LONG) with COMMAND_ACK, and waiting for a message with a deadline."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from prreach_gcs.link.client import LinkClient
from prreach_gcs.link.endpoint import Message, Transport
from prreach_gcs.link.errors import LinkTimeoutError
from prreach_gcs.link.ids import Result

__all__ = ["CommandAck", "CommandClient", "send_command_ack", "wait_for"]


def wait_for(
    transport: Transport,
    predicate: Callable[[Message], bool],
    timeout_s: float,
    *,
    clock: Callable[[], float] = time.monotonic,
) -> Message | None:
    """The first message satisfying ``predicate`` within ``timeout_s``, else ``None``.

    Messages that arrived in the same batch after the match are given back to the transport.
    """
    deadline = clock() + timeout_s
    while (remaining := deadline - clock()) > 0:
        batch = transport.poll(remaining)
        for index, message in enumerate(batch):
            if predicate(message):
                transport.unread(batch[index + 1 :])
                return message
    return None


class Sender(Protocol):
    """Anything that sends a message by name (an endpoint, a router)."""

    def send(self, name: str, **fields: Any) -> None: ...


def send_command_ack(
    transport: Sender,
    request: Message,
    result: int,
    *,
    progress: int = 0,
    result_param2: int = 0,
) -> None:
    """Answer the COMMAND_LONG ``request`` with a COMMAND_ACK addressed to its sender."""
    transport.send(
        "COMMAND_ACK",
        command=int(request["command"]),
        result=int(result),
        progress=progress,
        result_param2=result_param2,
        target_system=request.sysid,
        target_component=request.compid,
    )


@dataclass(frozen=True)
class CommandAck:
    """A vehicle's COMMAND_ACK: ``result`` is a MAV_RESULT value (0 = accepted)."""

    command: int
    result: int
    progress: int
    result_param2: int

    @property
    def accepted(self) -> bool:
        return self.result == Result.ACCEPTED


class CommandClient(LinkClient):
    """Send COMMAND_LONG and wait for its COMMAND_ACK, re-sending with rising ``confirmation``.

    Parameters mirror :class:`~prreach_gcs.link.params.ParamClient`.
    """

    default_timeout_s = 0.5
    default_retries = 3

    def long(self, command: int, *params: float) -> CommandAck:
        """Send ``command`` with up to seven params (missing ones are 0; NaN is allowed)."""
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        values = [*params, *([0.0] * (7 - len(params)))]
        for confirmation in range(self.retries + 1):
            self._link.send(
                "COMMAND_LONG",
                target_system=self.target[0],
                target_component=self.target[1],
                command=command,
                confirmation=confirmation,
                **{f"param{i + 1}": float(v) for i, v in enumerate(values)},
            )
            ack = wait_for(
                self._link, lambda m: self._is_ack(m, command), self.timeout_s, clock=self._clock
            )
            if ack is not None:
                return CommandAck(
                    command, int(ack["result"]), int(ack["progress"]), int(ack["result_param2"])
                )
        shown = ", ".join("nan" if math.isnan(v) else f"{v:g}" for v in values)
        raise LinkTimeoutError(
            f"COMMAND_LONG {command}({shown}) to {self.target}: no COMMAND_ACK after "
            f"{self.retries + 1} attempts of {self.timeout_s} s"
        )

    def _is_ack(self, message: Message, command: int) -> bool:
        return (
            message.name == "COMMAND_ACK"
            and message.sysid == self.target[0]
            and int(message["command"]) == command
        )

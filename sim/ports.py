"""One MAVLink link of the vehicle: its endpoint, its stream table and its signing policy."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from prreach_gcs.link import MavlinkEndpoint, Message
from sim.telemetry import Streams

__all__ = ["Handler", "Port", "StatusText"]


@dataclass
class Port:
    """One MAVLink link of the vehicle and its stream table."""

    name: str
    endpoint: MavlinkEndpoint
    streams: Streams
    require_signed: bool = False
    rejected_unsigned: int = 0
    refused_names: set[str] = field(default_factory=set)

    def send(self, name: str, **fields: Any) -> None:
        self.endpoint.send(name, **fields)


Handler = Callable[[Port, Message], None]  # reaction to one received message
StatusText = Callable[[int, str], None]  # (severity, text) to every ground station

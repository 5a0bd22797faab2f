"""Mission protocol, vehicle side (PX4 behaviour): upload, download, clear, set current.

An upload is received into a buffer and only replaces the active mission when every item has
arrived and validated, so an aborted or stale transfer never leaves a partial mission.  The
vehicle drives the upload: it requests item ``seq`` with MISSION_REQUEST_INT and re-requests
on silence (a wall-clock timeout: link timing does not scale with ``--speed``).  Duplicated
or out-of-order items are answered by re-requesting the item still missing; a repeated last
item after completion is answered by repeating the ACK.  Downloads are answered statelessly.
"""

from __future__ import annotations

import json
import logging
import math
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass

from prreach_gcs.link import Message, MissionItem
from prreach_gcs.link.ids import GLOBAL_FRAMES
from sim.constants import Cmd, MissionResult

__all__ = ["MissionServer", "validate_item"]

log = logging.getLogger(__name__)

_POSITION_FRAMES = GLOBAL_FRAMES
_NAV_WITH_POSITION = {Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_TIME, Cmd.NAV_TAKEOFF, Cmd.NAV_LAND}
_SUPPORTED_NAV = _NAV_WITH_POSITION | {Cmd.NAV_RETURN_TO_LAUNCH}
_NAV_RANGE = range(16, 100)  # MAV_CMD_NAV_* live below 100; DO_* are skipped if unknown
MISSION_TYPE_MISSION = 0

Send = Callable[..., None]  # send(name, **fields) on the link the peer spoke on


def validate_item(item: MissionItem) -> MissionResult:
    """PX4-style checks: supported frame and command, finite altitude, valid lat/lon."""
    if item.command in _NAV_RANGE and item.command not in _SUPPORTED_NAV:
        return MissionResult.UNSUPPORTED
    if item.command not in _NAV_WITH_POSITION:
        return MissionResult.ACCEPTED
    if item.frame not in _POSITION_FRAMES:
        return MissionResult.UNSUPPORTED_FRAME
    if not math.isfinite(item.z):
        return MissionResult.INVALID_PARAM7
    if not -900_000_000 <= item.x <= 900_000_000:
        return MissionResult.INVALID_PARAM5_X
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return MissionResult.INVALID_PARAM6_Y
    return MissionResult.ACCEPTED


@dataclass
class _Receive:
    send: Send
    peer: tuple[int, int]
    count: int
    items: list[MissionItem]
    deadline_s: float
    retries_left: int
    started_s: float


class MissionServer:
    """Holds the active mission and runs transfers with ground stations.

    Parameters
    ----------
    on_mission
        Called with the new item list when an upload completes or the mission is cleared.
    timeout_s, retries
        Re-request period and how many re-requests before an upload is abandoned.
    clock
        Monotonic wall clock in seconds.
    """

    def __init__(
        self,
        on_mission: Callable[[list[MissionItem]], None],
        *,
        timeout_s: float = 0.25,
        retries: int = 20,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.items: list[MissionItem] = []
        self._on_mission = on_mission
        self.timeout_s = timeout_s
        self.retries = retries
        self._clock = clock
        self._rx: _Receive | None = None
        self._last_done: tuple[tuple[int, int], int] | None = None  # (peer, count) of last upload

    def handle(self, message: Message, send: Send) -> None:
        """React to one mission-protocol message from a ground station."""
        handler = getattr(self, f"_on_{message.name.lower()}", None)
        if handler is not None:
            handler(message, send, (message.sysid, message.compid))

    def tick(self) -> None:
        """Re-request the missing item of a stalled upload; give up after ``retries``."""
        rx = self._rx
        if rx is None or self._clock() < rx.deadline_s:
            return
        if rx.retries_left <= 0:
            log.info(
                "mission upload from %s abandoned at item %d/%d", rx.peer, len(rx.items), rx.count
            )
            self._ack(rx.send, rx.peer, MissionResult.OPERATION_CANCELLED, MISSION_TYPE_MISSION)
            self._rx = None
            return
        rx.retries_left -= 1
        self._request(rx)

    # -- upload --------------------------------------------------------------------------
    def _on_mission_count(self, message: Message, send: Send, peer: tuple[int, int]) -> None:
        mission_type = int(message.get("mission_type", 0))
        if mission_type != MISSION_TYPE_MISSION:
            self._ack(send, peer, MissionResult.UNSUPPORTED, mission_type)
            return
        count = int(message["count"])
        rx, now_s = self._rx, self._clock()
        if (
            rx is not None
            and (rx.peer, rx.count) == (peer, count)
            and (now_s - rx.started_s < self.timeout_s)
        ):
            # The COUNT that began this transfer, duplicated or re-sent before our request got
            # through: restarting would throw away the items received since.
            self._request(rx)
            return
        if count == 0:
            self._install([], send, peer)
            return
        self._rx = _Receive(send, peer, count, [], 0.0, self.retries, now_s)
        self._request(self._rx)

    def _on_mission_item_int(self, message: Message, send: Send, peer: tuple[int, int]) -> None:
        rx = self._rx
        seq = int(message["seq"])
        if rx is None or rx.peer != peer:
            if self._last_done == (peer, seq + 1):  # our ACK was lost: repeat it
                self._ack(send, peer, MissionResult.ACCEPTED, MISSION_TYPE_MISSION)
            return
        if seq == len(rx.items):
            rx.items.append(MissionItem.from_message(message))
            rx.retries_left = self.retries
            if len(rx.items) == rx.count:
                self._finish(rx)
                return
        self._request(rx)  # next item, or the one still missing after a duplicate

    def _finish(self, rx: _Receive) -> None:
        self._rx = None
        for item in rx.items:
            result = validate_item(item)
            if result is not MissionResult.ACCEPTED:
                log.info("mission item %d rejected: %s", item.seq, result.name)
                self._ack(rx.send, rx.peer, result, MISSION_TYPE_MISSION)
                return
        self._install(rx.items, rx.send, rx.peer)

    @property
    def checksum(self) -> int:
        """CRC32 of the stored items, 0 without any: PX4's ``mission_id`` in MISSION_CURRENT
        and ``opaque_id`` in MISSION_ACK, which change whenever the mission does."""
        if not self.items:
            return 0
        text = json.dumps([item.to_fields() for item in self.items], sort_keys=True)
        return zlib.crc32(text.encode()) or 1

    def _install(self, items: list[MissionItem], send: Send, peer: tuple[int, int]) -> None:
        self.items = items
        self._last_done = (peer, len(items))
        self._ack(send, peer, MissionResult.ACCEPTED, MISSION_TYPE_MISSION)
        self._on_mission(items)

    def _request(self, rx: _Receive) -> None:
        rx.deadline_s = self._clock() + self.timeout_s
        rx.send(
            "MISSION_REQUEST_INT",
            target_system=rx.peer[0],
            target_component=rx.peer[1],
            seq=len(rx.items),
            mission_type=MISSION_TYPE_MISSION,
        )

    # -- download, clear -----------------------------------------------------------------
    def _on_mission_request_list(self, message: Message, send: Send, peer: tuple[int, int]) -> None:
        mission_type = int(message.get("mission_type", 0))
        count = len(self.items) if mission_type == MISSION_TYPE_MISSION else 0
        send(
            "MISSION_COUNT",
            target_system=peer[0],
            target_component=peer[1],
            count=count,
            mission_type=mission_type,
        )

    def _on_mission_request_int(self, message: Message, send: Send, peer: tuple[int, int]) -> None:
        seq = int(message["seq"])
        if int(message.get("mission_type", 0)) != MISSION_TYPE_MISSION or not 0 <= seq < len(
            self.items
        ):
            self._ack(
                send, peer, MissionResult.INVALID_SEQUENCE, int(message.get("mission_type", 0))
            )
            return
        fields = self.items[seq].to_fields()
        send("MISSION_ITEM_INT", target_system=peer[0], target_component=peer[1], **fields)

    _on_mission_request = _on_mission_request_int  # answered with ITEM_INT (we claim MISSION_INT)

    def _on_mission_clear_all(self, message: Message, send: Send, peer: tuple[int, int]) -> None:
        mission_type = int(message.get("mission_type", 0))
        if mission_type == MISSION_TYPE_MISSION:
            self._rx = None
            self._install([], send, peer)
        else:
            self._ack(send, peer, MissionResult.ACCEPTED, mission_type)

    def _ack(
        self, send: Send, peer: tuple[int, int], result: MissionResult, mission_type: int
    ) -> None:
        send(
            "MISSION_ACK",
            target_system=peer[0],
            target_component=peer[1],
            type=int(result),
            mission_type=mission_type,
            opaque_id=self.checksum if mission_type == MISSION_TYPE_MISSION else 0,
        )

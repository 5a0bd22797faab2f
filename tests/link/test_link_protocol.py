"""Protocol clients against a scripted fake vehicle and a fake clock (no sockets)."""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Callable
from typing import Any

import pytest

from prreach_gcs.link import (
    LinkTimeoutError,
    Message,
    MissionClient,
    MissionItem,
    ParamClient,
    ParamType,
    ProtocolError,
    decode_param_value,
    encode_param_value,
    wait_for,
)

VEHICLE = 1


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class FakeLink:
    """Records what the client sends; ``respond`` maps a sent message to vehicle replies."""

    def __init__(self, clock: FakeClock, respond: Callable[[str, dict[str, Any]], list[Message]]):
        self.clock = clock
        self.respond = respond
        self.sent: list[tuple[str, dict[str, Any]]] = []
        self.inbox: list[Message] = []

    def send(self, name: str, **fields: Any) -> None:
        self.sent.append((name, fields))
        self.inbox.extend(self.respond(name, fields))

    def unread(self, messages: list[Message]) -> None:
        self.inbox = list(messages) + self.inbox

    def poll(self, timeout_s: float) -> list[Message]:
        if self.inbox:
            out, self.inbox = self.inbox, []
            return out
        self.clock.now += timeout_s  # nothing arrives: time passes
        return []


def msg(name: str, **fields: Any) -> Message:
    return Message(name, 0, VEHICLE, 1, fields)


@pytest.mark.parametrize(
    ("value", "kind"),
    [
        (7, ParamType.INT32),
        (-123456, ParamType.INT32),
        (200, ParamType.UINT8),
        (1.25, ParamType.REAL32),
    ],
)
def test_param_encoding_round_trips(value, kind) -> None:
    assert decode_param_value(encode_param_value(value, kind), kind) == value


def test_int32_is_bytewise_not_a_cast() -> None:
    assert encode_param_value(1, ParamType.INT32) == struct.unpack("<f", b"\x01\x00\x00\x00")[0]
    assert math.isnan(decode_param_value(float("nan"), ParamType.REAL32))


def _good_vehicle(items: list[MissionItem]) -> Callable[[str, dict[str, Any]], list[Message]]:
    def respond(name: str, fields: dict[str, Any]) -> list[Message]:
        if name == "MISSION_COUNT":
            return [msg("MISSION_REQUEST_INT", seq=0, mission_type=0)]
        if name == "MISSION_ITEM_INT":
            seq = fields["seq"]
            if seq + 1 < fields.get("count", len(items)):
                return [msg("MISSION_REQUEST_INT", seq=seq + 1, mission_type=0)]
            return [msg("MISSION_ACK", type=0, mission_type=0)]
        return []

    return respond


def _items(n: int) -> list[MissionItem]:
    return [MissionItem(seq, 6, 16, x=seq, y=-seq, z=30.0) for seq in range(n)]


def test_upload_sends_each_requested_item() -> None:
    clock = FakeClock()
    link = FakeLink(clock, _good_vehicle(_items(3)))
    MissionClient(link, VEHICLE, clock=clock).upload(_items(3))
    assert [f["seq"] for n, f in link.sent if n == "MISSION_ITEM_INT"] == [0, 1, 2]


def test_upload_resends_items_but_gives_up_after_some_retries() -> None:
    clock = FakeClock()

    def respond(name: str, fields: dict[str, Any]) -> list[Message]:
        if name == "MISSION_COUNT":
            return [msg("MISSION_REQUEST_INT", seq=0, mission_type=0)]
        return []  # the vehicle goes silent after the first request

    link = FakeLink(clock, respond)
    client = MissionClient(link, VEHICLE, timeout_s=0.25, retries=4, clock=clock)
    with pytest.raises(LinkTimeoutError, match="no progress after 4 re-sends"):
        client.upload(_items(3))
    assert [n for n, _ in link.sent].count("MISSION_ITEM_INT") == 5
    assert clock.now == pytest.approx(1.25)


def test_upload_survives_a_lost_ack_after_a_stale_request() -> None:
    """The final ACK is lost and a late duplicate request for item 1 arrives: the re-sends
    must go back to the final item, the only one a finished vehicle answers (with its ACK)."""
    clock = FakeClock()
    finished = False

    def respond(name: str, fields: dict[str, Any]) -> list[Message]:
        nonlocal finished
        if name == "MISSION_COUNT":
            return [msg("MISSION_REQUEST_INT", seq=0, mission_type=0)]
        seq = fields["seq"]
        if finished:  # like the simulator and PX4: only a repeat of the final item is answered
            return [msg("MISSION_ACK", type=0, mission_type=0)] if seq == 2 else []
        if seq < 2:
            return [msg("MISSION_REQUEST_INT", seq=seq + 1, mission_type=0)]
        finished = True
        return [msg("MISSION_REQUEST_INT", seq=1, mission_type=0)]  # ACK lost, stale request

    link = FakeLink(clock, respond)
    MissionClient(link, VEHICLE, timeout_s=0.25, retries=3, clock=clock).upload(_items(3))
    assert [f["seq"] for n, f in link.sent if n == "MISSION_ITEM_INT"] == [0, 1, 2, 1, 2]


def test_upload_reports_a_rejection() -> None:
    clock = FakeClock()

    def respond(name: str, fields: dict[str, Any]) -> list[Message]:
        return [msg("MISSION_ACK", type=12, mission_type=0)] if name == "MISSION_COUNT" else []

    with pytest.raises(ProtocolError, match="MISSION_ACK type 12"):
        MissionClient(FakeLink(clock, respond), VEHICLE, clock=clock).upload(_items(2))


def test_download_ignores_random_messages() -> None:
    clock = FakeClock()
    rng = random.Random(5)
    items = _items(4)

    def noise() -> list[Message]:
        stray = MissionItem(rng.randint(4, 9), 6, 16, x=rng.randint(-99, 99), z=rng.random())
        return [
            msg("MISSION_ITEM_INT", **stray.to_fields()),  # items out of sequence
            msg("MISSION_ACK", type=rng.randint(0, 15), mission_type=0),
            msg("MISSION_COUNT", count=rng.randint(0, 9), mission_type=1),  # another list
            msg("HEARTBEAT", type=2),
        ]

    def respond(name: str, fields: dict[str, Any]) -> list[Message]:
        if name == "MISSION_REQUEST_LIST":
            return [msg("MISSION_COUNT", count=4, mission_type=0), *noise()]
        if name == "MISSION_REQUEST_INT":
            return [*noise(), msg("MISSION_ITEM_INT", **items[fields["seq"]].to_fields())]
        return noise()

    assert MissionClient(FakeLink(clock, respond), VEHICLE, clock=clock).download() == items


def test_param_set_retries_then_times_out() -> None:
    clock = FakeClock()
    link = FakeLink(clock, lambda name, fields: [])
    client = ParamClient(link, VEHICLE, timeout_s=0.5, retries=2, clock=clock)
    with pytest.raises(LinkTimeoutError, match=r"PARAM_SET X=1\.0: no PARAM_VALUE"):
        client.set("X", 1.0, ParamType.REAL32)
    assert len(link.sent) == 3


def test_messages_after_a_match_are_kept_for_the_next_reader() -> None:
    clock = FakeClock()
    link = FakeLink(clock, lambda name, fields: [])
    link.inbox = [msg("COMMAND_ACK", command=512), msg("AUTOPILOT_VERSION", capabilities=4)]
    assert wait_for(link, lambda m: m.name == "COMMAND_ACK", 1.0, clock=clock) is not None
    assert wait_for(link, lambda m: m.name == "AUTOPILOT_VERSION", 1.0, clock=clock) is not None


class ParamVehicle:
    """Answers PARAM_SET and PARAM_REQUEST_READ as PX4 does; ``drop`` and ``stale`` name
    answers to lose, or to answer once with an old value first."""

    def __init__(self, link_clock: FakeClock, *, drop=(), stale=(), refuse=()) -> None:
        self.values: dict[str, float] = {}
        self.drop, self.stale, self.refuse = set(drop), set(stale), set(refuse)
        self.link = FakeLink(link_clock, self.respond)
        self.max_in_flight = 0

    def respond(self, name: str, fields: dict[str, Any]) -> list[Message]:
        # every answer still in the inbox belongs to a request the client has not seen answered
        self.max_in_flight = max(self.max_in_flight, len(self.link.inbox) + 1)
        param = fields["param_id"]
        if name == "PARAM_SET" and param not in self.refuse:
            self.values[param] = fields["param_value"]
        if param in self.drop:
            self.drop.discard(param)
            return []
        if param in self.stale:
            self.stale.discard(param)
            return [self.param_value(param, -99.0)]
        return [self.param_value(param, self.values.get(param, 0.0))]

    @staticmethod
    def param_value(param: str, value: float) -> Message:
        return msg("PARAM_VALUE", param_id=param, param_value=value, param_type=9,
                   param_index=-1, param_count=48)  # fmt: skip

    def sent(self, name: str) -> list[str]:
        return [fields["param_id"] for kind, fields in self.link.sent if kind == name]


def _values(n: int) -> dict[str, tuple[float, ParamType]]:
    return {f"P{i}": (float(i) + 0.5, ParamType.REAL32) for i in range(n)}


def test_set_many_keeps_its_window_and_resends_only_the_lost_echoes() -> None:
    clock = FakeClock()
    vehicle = ParamVehicle(clock, drop={"P3", "P17", "P40"})
    client = ParamClient(vehicle.link, VEHICLE, timeout_s=0.5, retries=2, clock=clock)
    echoes = client.set_many(_values(48), window=8)
    assert {n: p.value for n, p in echoes.items()} == {n: v for n, (v, _) in _values(48).items()}
    sent = vehicle.sent("PARAM_SET")
    assert sorted(sent) == sorted([*_values(48), "P3", "P17", "P40"])  # each lost one once more
    assert 1 < vehicle.max_in_flight <= 8


def test_a_stale_echo_is_not_taken_for_the_answer() -> None:
    clock = FakeClock()
    vehicle = ParamVehicle(clock, stale={"P5"})
    client = ParamClient(vehicle.link, VEHICLE, timeout_s=0.5, retries=2, clock=clock)
    assert client.set_many(_values(10))["P5"].value == 5.5
    assert vehicle.sent("PARAM_SET").count("P5") == 2
    vehicle.stale = {"P7"}
    assert client.read_back({n: v for n, (v, _) in _values(10).items()})["P7"].value == 7.5
    assert vehicle.sent("PARAM_REQUEST_READ").count("P7") == 2


def test_set_many_names_a_value_the_vehicle_keeps_refusing() -> None:
    clock = FakeClock()
    vehicle = ParamVehicle(clock, refuse={"P2"})
    client = ParamClient(vehicle.link, VEHICLE, timeout_s=0.5, retries=2, clock=clock)
    with pytest.raises(ProtocolError, match=r"PARAM_SET P2: the vehicle answered 0\.0 after 3"):
        client.set_many(_values(6))
    assert vehicle.sent("PARAM_SET").count("P2") == 3


def test_read_back_times_out_on_silence() -> None:
    clock = FakeClock()
    link = FakeLink(clock, lambda name, fields: [])
    client = ParamClient(link, VEHICLE, timeout_s=0.5, retries=2, clock=clock)
    with pytest.raises(LinkTimeoutError, match="PARAM_REQUEST_READ P0: no PARAM_VALUE after 3"):
        client.read_back({"P0": 1.0, "P1": 2.0})
    assert [fields["param_id"] for _, fields in link.sent].count("P0") == 3

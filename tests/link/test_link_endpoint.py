"""The endpoint's codec: each UDP datagram is parsed on its own, hostile ones are skipped."""

from __future__ import annotations

import random

import pytest

from prreach_gcs.link import MavlinkEndpoint


@pytest.fixture
def pair():
    sender = MavlinkEndpoint(0, None, sysid=255, compid=190)
    receiver = MavlinkEndpoint(0, None, sysid=1, compid=1)
    yield sender, receiver
    sender.close()
    receiver.close()


def _param_request(sender: MavlinkEndpoint) -> bytes:
    return sender.encode(
        "PARAM_REQUEST_READ",
        target_system=1,
        target_component=1,
        param_id="MPC_XY_CRUISE",
        param_index=-1,
    )


def test_a_truncated_datagram_does_not_swallow_the_next_frame(pair) -> None:
    sender, receiver = pair
    # MAVLink 2 header claiming a 255-byte payload, then nothing: a stream parser would wait
    # for 255 more bytes and eat the next several real frames as that payload.
    stub = bytes([0xFD, 255, 0, 0, 0, 1, 1, 0, 0, 0])
    assert receiver.decode(stub) == []
    messages = receiver.decode(_param_request(sender))
    assert [m.name for m in messages] == ["PARAM_REQUEST_READ"]
    assert messages[0].fields["param_id"] == "MPC_XY_CRUISE"


def test_every_valid_frame_after_random_garbage_is_decoded(pair) -> None:
    sender, receiver = pair
    valid = _param_request(sender)
    rng = random.Random(3)
    for _ in range(500):
        receiver.decode(b"\xfd" + rng.randbytes(rng.randint(0, 280)))
        receiver.decode(valid[: rng.randrange(len(valid))])
        assert [m.name for m in receiver.decode(valid)] == ["PARAM_REQUEST_READ"]


def test_several_frames_in_one_datagram_are_all_decoded(pair) -> None:
    sender, receiver = pair
    frame = _param_request(sender)
    assert [m.name for m in receiver.decode(frame * 3)] == ["PARAM_REQUEST_READ"] * 3


def test_px4_mission_checksum_extensions_round_trip_and_stay_readable_by_plain_pymavlink():
    from pymavlink.dialects.v20 import common

    from prreach_gcs.link import MavlinkEndpoint

    with MavlinkEndpoint(0, None, sysid=1, compid=1) as codec:
        frame = codec.encode("MISSION_CURRENT", seq=1, total=4, mission_state=2,
                             mission_mode=1, mission_id=0xDEADBEEF)  # fmt: skip
        (current,) = codec.decode(frame)
        ack = codec.encode("MISSION_ACK", target_system=9, target_component=1, type=0,
                           mission_type=0, opaque_id=1234)  # fmt: skip
        (acked,) = codec.decode(ack)
    assert current["mission_id"] == 0xDEADBEEF and current["total"] == 4
    assert acked["opaque_id"] == 1234 and acked["target_system"] == 9
    (plain,) = common.MAVLink(None, 1, 1).parse_buffer(frame)
    assert plain.get_type() == "MISSION_CURRENT" and plain.total == 4

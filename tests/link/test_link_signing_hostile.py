"""Signing against hostile frames: forged timestamps, unsigned frames, wrong or missing keys."""

from __future__ import annotations

import logging
import os

import pytest

from prreach_gcs.link import MavlinkEndpoint, wait_for
from prreach_gcs.link.endpoint import PX4_UNSIGNED_MESSAGES, px4_accepts_unsigned

KEY, WRONG = os.urandom(32), os.urandom(32)
HEARTBEAT = {"type": 6, "autopilot": 8, "base_mode": 0, "custom_mode": 0, "system_status": 4,
             "mavlink_version": 3}  # fmt: skip
RADIO_STATUS = {"rssi": 1, "remrssi": 2, "txbuf": 3, "noise": 4, "remnoise": 5, "rxerrors": 0,
                "fixed": 0}  # fmt: skip


def _listener(**kwargs) -> MavlinkEndpoint:
    return MavlinkEndpoint(0, None, sysid=1, compid=1, signing_key=KEY, **kwargs)


def _sender(listener: MavlinkEndpoint, key: bytes | None, sysid: int = 255) -> MavlinkEndpoint:
    return MavlinkEndpoint(0, ("127.0.0.1", listener.local_port), sysid=sysid, compid=190,
                           signing_key=key)  # fmt: skip


def test_forged_frames_with_a_future_timestamp_do_not_lock_out_the_real_sender():
    with _listener() as vehicle, _sender(vehicle, KEY) as gcs, _sender(vehicle, WRONG) as forger:
        forger._mav.signing.timestamp = 2**47  # far in the future, same stream as the GCS
        for _ in range(5):
            forger.send("HEARTBEAT", **HEARTBEAT)
        forged: list = []
        wait_for(vehicle, lambda m: forged.append(m) or len(forged) == 5, 2.0)
        assert len(forged) == 5 and not any(m.signed for m in forged)
        assert all(m.carried_signature for m in forged)
        gcs.send("HEARTBEAT", **HEARTBEAT)
        genuine = wait_for(vehicle, lambda m: m.name == "HEARTBEAT", 2.0)
        assert genuine is not None and genuine.signed, "the real GCS's frame still verifies"
        assert vehicle._mav.signing.timestamp < 2**47


def test_a_strict_link_takes_only_signed_frames_and_what_px4_takes_unsigned():
    assert sorted(PX4_UNSIGNED_MESSAGES) == [109, 246, 247]  # RADIO_STATUS, ADSB_VEHICLE, COLLISION
    with _listener(accept_unsigned=px4_accepts_unsigned) as service, \
            _sender(service, None) as spoofer, _sender(service, WRONG) as forger, \
            _sender(service, KEY) as vehicle:  # fmt: skip
        spoofer.send("HEARTBEAT", **HEARTBEAT)
        forger.send("HEARTBEAT", **HEARTBEAT)
        spoofer.send("RADIO_STATUS", **RADIO_STATUS)
        vehicle.send("HEARTBEAT", **HEARTBEAT)
        got = []
        wait_for(service, lambda m: got.append(m) or len(got) >= 2, 2.0)
        wait_for(service, lambda m: got.append(m) and False, 0.5)
        assert [(m.name, m.signed) for m in got] == [("RADIO_STATUS", False), ("HEARTBEAT", True)]
        assert service.rejected_unsigned == 2


@pytest.mark.parametrize(("ours", "theirs", "words"), [
    (None, KEY, "the peer signs its frames but this link has no signing key"),
    (WRONG, KEY, "do not verify with this link's signing key (a wrong key?)"),
])  # fmt: skip
def test_a_missing_or_wrong_key_is_named_once(caplog, ours, theirs, words):
    with MavlinkEndpoint(0, None, sysid=1, compid=1, signing_key=ours,
                         accept_unsigned=None if ours is None else px4_accepts_unsigned) as link, \
            _sender(link, theirs) as peer, caplog.at_level(logging.WARNING):  # fmt: skip
        for _ in range(3):
            peer.send("HEARTBEAT", **HEARTBEAT)
        wait_for(link, lambda m: False, 1.0)
    assert [r.getMessage() for r in caplog.records].count(
        next(r.getMessage() for r in caplog.records if words in r.getMessage())
    ) == 1

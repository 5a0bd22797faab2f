"""Vehicle leases on SQLite and PostgreSQL: one holder at a time, take-over after a holder
dies, hand-back on a clean stop, and no commanding past the last renewal's ttl."""

from __future__ import annotations

import time

from prreach_gcs.service.lease import LeaseKeeper, lease_holders
from sim.harness import poll_until

VEHICLE = "mavlink:1"


class Changes(list):
    def __call__(self, held: bool) -> None:
        self.append(held)


def test_one_replica_holds_a_vehicle_and_renews_it(open_store):
    first, second = Changes(), Changes()
    a = LeaseKeeper(open_store(), holder="a", ttl_s=2.0, renew_s=0.1).start()
    b = LeaseKeeper(open_store(), holder="b", ttl_s=2.0, renew_s=0.1).start()
    try:
        a.watch(VEHICLE, first)
        b.watch(VEHICLE, second)
        time.sleep(4.5)  # more than two ttls: a keeps renewing, b keeps trying
        assert a.holds(VEHICLE) and not b.holds(VEHICLE)
        assert (first, second) == ([True], [])
        holder, term, left_s = lease_holders(a.store)[VEHICLE]
        assert (holder, term) == ("a", 1) and 0 < left_s <= 2.0
    finally:
        a.stop()
        b.stop()


def test_a_dead_holders_vehicle_is_taken_after_the_ttl(open_store):
    dead = LeaseKeeper(open_store(), holder="dead", ttl_s=1.0)  # takes once, never renews
    # The ttl runs from the database's clock when the take began (PostgreSQL's now() is its
    # transaction's start), so time it from before the call, not from its return.
    taken_s = time.monotonic()
    dead.watch(VEHICLE, Changes())
    assert dead.holds(VEHICLE)
    heir_changes = Changes()
    heir = LeaseKeeper(open_store(), holder="heir", ttl_s=1.0, renew_s=0.05).start()
    try:
        heir.watch(VEHICLE, heir_changes)
        assert not heir.holds(VEHICLE)
        poll_until(lambda: heir.holds(VEHICLE), 5.0, "the heir to take the lease")
        waited_s = time.monotonic() - taken_s
        assert 1.0 <= waited_s < 2.5
        assert not dead.holds(VEHICLE)  # by its own clock, before anyone else could take it
        assert heir_changes == [True]
        assert lease_holders(heir.store)[VEHICLE][:2] == ("heir", 2)
    finally:
        heir.stop()


def test_a_clean_stop_hands_the_vehicle_over_at_once(open_store):
    a = LeaseKeeper(open_store(), holder="a", ttl_s=10.0, renew_s=0.1).start()
    b = LeaseKeeper(open_store(), holder="b", ttl_s=10.0, renew_s=0.1).start()
    lost = Changes()
    try:
        a.watch(VEHICLE, lost)
        b.watch(VEHICLE, Changes())
        stopped_s = time.monotonic()
        a.stop()
        poll_until(lambda: b.holds(VEHICLE), 3.0, "b to take the released lease")
        assert time.monotonic() - stopped_s < 3.0  # far less than the 10 s ttl
        assert not a.holds(VEHICLE)
    finally:
        b.stop()


def test_a_holder_stops_commanding_when_its_renewals_stop_arriving(open_store):
    now = [100.0]
    a = LeaseKeeper(open_store(), holder="a", ttl_s=3.0, clock=lambda: now[0])
    a.watch(VEHICLE, Changes())
    assert a.holds(VEHICLE) and a.holds(VEHICLE, for_s=2.9)
    assert not a.holds(VEHICLE, for_s=3.0)
    now[0] += 3.0  # no renewal got through in a whole ttl
    assert not a.holds(VEHICLE)

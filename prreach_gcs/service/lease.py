"""Vehicle leases: of several service replicas on one database, one commands each vehicle.

A lease is a row of ``vehicle_leases`` (vehicle, holder, term, expiry).  A replica takes a
vehicle's lease when the row is free or expired, and renews it every ``renew_s`` while it
runs; the database's own clock stamps every expiry, so replicas on hosts with skewed clocks
agree.  The holder commands the vehicle (rate requests, arm authorisation, gain uploads); the
others only watch, keeping their own assessment and hazard state ready.  When the holder
dies it stops renewing, and within ``ttl_s`` another replica takes the lease and carries on.

A replica treats its lease as held only until ``ttl_s`` after it *sent* its last successful
renewal (a lower bound of the expiry the database wrote), so it stops commanding before any
other replica can take over, even when the database is unreachable.  Acquire and renew are
one atomic upsert: ``INSERT ... ON CONFLICT (vehicle) DO UPDATE ... WHERE holder = me OR
expires_s < now`` (PostgreSQL and SQLite alike).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from sqlalchemy import ColumnElement, case, func, literal, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.exc import SQLAlchemyError

from prreach_gcs.store import Store, VehicleLease

__all__ = ["LeaseKeeper", "lease_holders", "replica_name", "vehicle_lease_key"]

log = logging.getLogger(__name__)

DEFAULT_TTL_S = 3.0


def replica_name() -> str:
    """``host:pid:random``: unique among the replicas sharing a database."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


def vehicle_lease_key(system_id: int) -> str:
    """The lease of MAVLink system ``system_id`` (system ids are unique within a fleet, and
    replicas may hear one vehicle on different links)."""
    return f"mavlink:{system_id}"


@dataclass
class _Held:
    on_change: Callable[[bool], None]
    valid_until_s: float = -1.0  # local monotonic clock
    term: int | None = None

    def held(self, now_s: float) -> bool:
        return now_s < self.valid_until_s


class LeaseKeeper:
    """This replica's leases; one thread takes and renews them (:meth:`start`, :meth:`stop`)."""

    def __init__(
        self,
        store: Store,
        *,
        holder: str | None = None,
        ttl_s: float = DEFAULT_TTL_S,
        renew_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if ttl_s <= 0:
            raise ValueError(f"lease ttl must be positive, got {ttl_s}")
        self.store, self.ttl_s, self.clock = store, ttl_s, clock
        self.renew_s = ttl_s / 4 if renew_s is None else renew_s
        self.holder = holder or replica_name()
        self._leases: dict[str, _Held] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="leases", daemon=True)

    # -- what the vehicle sessions use ----------------------------------------------------
    def watch(self, vehicle: str, on_change: Callable[[bool], None]) -> None:
        """Compete for ``vehicle``; ``on_change(True)`` when this replica takes it,
        ``on_change(False)`` when it loses it (called on the lease thread)."""
        with self._lock:
            self._leases[vehicle] = _Held(on_change)
        self._refresh(vehicle)

    def holds(self, vehicle: str, *, for_s: float = 0.0) -> bool:
        """Whether this replica may command ``vehicle`` for the next ``for_s`` seconds."""
        with self._lock:
            lease = self._leases.get(vehicle)
        return lease is not None and lease.held(self.clock() + for_s)

    def term(self, vehicle: str) -> int | None:
        """The lease's hand-over count while this replica holds it."""
        with self._lock:
            lease = self._leases.get(vehicle)
        return None if lease is None or not lease.held(self.clock()) else lease.term

    # -- lifecycle ------------------------------------------------------------------------
    def start(self) -> LeaseKeeper:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop renewing and give back every held lease, so another replica need not wait
        for the expiry."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        with self._lock:
            vehicles = [v for v, lease in self._leases.items() if lease.held(self.clock())]
            for vehicle in vehicles:
                self._leases[vehicle].valid_until_s = -1.0
        for vehicle in vehicles:
            self._release(vehicle)

    def _run(self) -> None:
        while not self._stop.wait(self.renew_s):
            with self._lock:
                vehicles = list(self._leases)
            for vehicle in vehicles:
                self._refresh(vehicle)

    def _refresh(self, vehicle: str) -> None:
        sent_s = self.clock()
        try:
            term = self._acquire(vehicle)
        except SQLAlchemyError as error:
            log.warning("lease %s: database unavailable (%s)", vehicle, type(error).__name__)
            term = None
        with self._lock:
            lease = self._leases.get(vehicle)
            if lease is None:
                return
            was_held = lease.held(sent_s)
            if term is not None:
                lease.valid_until_s, lease.term = sent_s + self.ttl_s, term
            now_held = lease.held(self.clock())
        if now_held != was_held:
            log.info("lease %s %s by %s", vehicle, "taken" if now_held else "lost", self.holder)
            lease.on_change(now_held)

    # -- SQL ------------------------------------------------------------------------------
    def _acquire(self, vehicle: str) -> int | None:
        """Take or renew the lease; its term if this replica holds it now, else ``None``."""
        table = VehicleLease.__table__
        with self.store.session() as session:
            dialect = session.get_bind().dialect.name
            insert = {"postgresql": postgresql.insert, "sqlite": sqlite.insert}[dialect]
            now = _database_now(dialect)
            statement = insert(table).values(
                vehicle=vehicle,
                holder=self.holder,
                term=1,
                acquired_s=now,
                renewed_s=now,
                expires_s=now + self.ttl_s,
            )
            ours = table.c.holder == self.holder
            statement = statement.on_conflict_do_update(
                index_elements=[table.c.vehicle],
                set_={
                    "holder": self.holder,
                    "term": case((ours, table.c.term), else_=table.c.term + 1),
                    "acquired_s": case((ours, table.c.acquired_s), else_=now),
                    "renewed_s": now,
                    "expires_s": now + self.ttl_s,
                },
                where=ours | (table.c.expires_s < now),
            ).returning(table.c.term)
            return session.execute(statement).scalar_one_or_none()

    def _release(self, vehicle: str) -> None:
        table = VehicleLease.__table__
        try:
            with self.store.session() as session:
                now = _database_now(session.get_bind().dialect.name)
                session.execute(
                    update(table)
                    .where(table.c.vehicle == vehicle, table.c.holder == self.holder)
                    .values(expires_s=now)
                )
        except SQLAlchemyError as error:  # it expires by itself
            log.warning("lease %s: not released (%s)", vehicle, type(error).__name__)


def _database_now(dialect: str) -> ColumnElement[float]:
    """Seconds since the epoch on the database server's clock."""
    if dialect == "postgresql":
        return func.extract("epoch", func.clock_timestamp())
    return (func.julianday("now") - literal(2440587.5)) * literal(86400.0)


def lease_holders(store: Store) -> dict[str, tuple[str, int, float]]:
    """Every lease: vehicle -> (holder, term, seconds until expiry); for operators and tests."""
    table = VehicleLease.__table__
    with store.session() as session:
        now = _database_now(session.get_bind().dialect.name)
        rows = session.execute(
            select(table.c.vehicle, table.c.holder, table.c.term, table.c.expires_s - now)
        )
        return {vehicle: (holder, term, left) for vehicle, holder, term, left in rows}

"""The :class:`Store`: short, thread-safe transactions behind small repository methods.

Every method opens its own session and commits before returning, so the service can call it
from telemetry, worker and HTTP threads alike.  Returned objects are detached snapshots
(``expire_on_commit=False``): read them freely, change the database only through the store.

At ~480 lines this is over the project's 400: it is one repository class with one short
method per operation on each table (vehicles, missions, assessments, gain sets, flights,
events, batches), all sharing the session and lookup helpers at its end; split by table it
would become mixins over that machinery, which hides more than it separates.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from datetime import datetime
from typing import Any, TypeVar, cast

import numpy as np
from sqlalchemy import Connection, CursorResult, Engine, Select, func, select, update
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError, InterfaceError, NoSuchModuleError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from prreach_gcs.store.database import DEFAULT_URL, READ_ONLY, database_url, make_engine
from prreach_gcs.store.migrate import upgrade
from prreach_gcs.store.models import (
    Assessment,
    AssessmentBatch,
    AssessmentRisk,
    AssessmentStatus,
    Base,
    BatchItem,
    BatchStatus,
    Event,
    EventKind,
    Flight,
    GainOrigin,
    GainSet,
    GainStatus,
    MissionRecord,
    Vehicle,
    Verdict,
    utc_now,
)
from prreach_gcs.store.raw import RawReads

__all__ = ["NotFoundError", "RiskRow", "Store", "StoreUnavailableError", "create_store"]

GAIN_SHAPE = (4, 12)
Row = TypeVar("Row", bound=Base)


class NotFoundError(LookupError):
    """A record asked for by id does not exist."""


@dataclass(frozen=True)
class RiskRow:
    """One line of an assessment's breakdown; ``leg=None`` means the whole mission."""

    cause: str
    outcome: str
    risk: float
    leg: int | None = None


def create_store(
    url: str | None = None,
    *,
    schema: str | None = None,
    create_schema: bool = True,
    echo: bool = False,
) -> Store:
    """Open the store at ``url`` (default ``sqlite:///prreach-gcs.db``), migrated to the
    newest schema unless ``create_schema`` is false.

    ``postgresql+psycopg://user@host:5432/db`` selects PostgreSQL; ``schema`` puts every
    table in that PostgreSQL schema (created if missing).
    """
    url = url or DEFAULT_URL
    try:
        store = Store(make_engine(url, schema=schema, echo=echo))
        if create_schema:
            store.upgrade()
    except (ArgumentError, NoSuchModuleError) as error:
        raise ValueError(f"--db {url!r} is not a database URL or SQLite file path") from error
    except (OperationalError, InterfaceError) as error:
        reason = str(error.orig or error).strip().splitlines()[0]
        raise StoreUnavailableError(f"cannot open the database {_shown(url)}: {reason}") from error
    return store


def _shown(url: str) -> str:
    """``url`` with any password masked, for messages."""
    try:
        return make_url(database_url(url)).render_as_string(hide_password=True)
    except ArgumentError:
        return url


class StoreUnavailableError(ConnectionError):
    """The database cannot be reached or opened (server down, bad credentials, bad file)."""


class Store:
    """Persistence of vehicles, missions, assessments, gain sets, flights and events."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.raw = RawReads(engine)  # the API's per-request validators
        self._sessions = sessionmaker(engine, expire_on_commit=False)
        # The session of the thread's :meth:`transaction` (threads start without one).
        self._transaction: ContextVar[Session | None] = ContextVar(
            f"store-transaction-{id(self)}", default=None
        )
        self._event_listeners: list[Callable[[Event], None]] = []

    def on_event(self, listener: Callable[[Event], None]) -> None:
        """Call ``listener(event)`` after each event this store records (committed), on the
        recording thread: it must be quick (e.g. put the event on a queue)."""
        self._event_listeners.append(listener)

    def upgrade(self) -> str | None:
        """Migrate to the newest schema (idempotent; existing data is kept); the revision."""
        return upgrade(self.engine)

    def drop_all(self) -> None:
        Base.metadata.drop_all(self.engine)

    def dispose(self) -> None:
        """Close every pooled connection (the store can be reopened with :func:`create_store`)."""
        self.engine.dispose()

    @contextmanager
    def session(self) -> Iterator[Session]:
        """A session in one transaction: committed on success, rolled back on error (inside
        :meth:`transaction`: that one's)."""
        current = self._transaction.get()
        if current is not None:
            yield current
            return
        with self._sessions.begin() as session:
            yield session

    @contextmanager
    def transaction(self) -> Iterator[None]:
        """Make every store call of this thread inside one transaction: all of them are
        stored, or (an error, a crash) none.  For writes that mean something only together
        (an assessment and its gain sets); events recorded inside are announced before the
        commit, so record none."""
        if self._transaction.get() is not None:  # already inside one
            yield
            return
        with self._sessions.begin() as session:
            token = self._transaction.set(session)
            try:
                yield
            finally:
                self._transaction.reset(token)

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A session that only reads (SQLite: a deferred transaction, no write lock; inside
        :meth:`transaction`: that one, which sees its own writes)."""
        current = self._transaction.get()
        if current is not None:
            yield current
            return
        with self._sessions.begin() as session:
            session.connection(execution_options={READ_ONLY: True})
            yield session

    @contextmanager
    def reading(self) -> Iterator[Connection]:
        """A connection in a read-only transaction for Core queries: rows, not ORM objects
        (the API's per-request reads cost a fraction of a session's)."""
        with self.engine.connect() as connection:
            connection.execution_options(**{READ_ONLY: True})
            with connection.begin():
                yield connection

    # -- vehicles -------------------------------------------------------------------------
    def upsert_vehicle(
        self, key: str, *, system_id: int, component_id: int = 1, name: str | None = None
    ) -> Vehicle:
        """The vehicle with ``key``, created on first sight; ``last_seen_at`` is refreshed."""
        with self.session() as session:
            vehicle = session.scalars(select(Vehicle).where(Vehicle.key == key)).one_or_none()
            if vehicle is None:
                vehicle = Vehicle(key=key, system_id=system_id, component_id=component_id)
                session.add(vehicle)
            vehicle.system_id, vehicle.component_id = system_id, component_id
            vehicle.name = name if name is not None else vehicle.name
            vehicle.last_seen_at = utc_now()
            session.flush()
            return vehicle

    def vehicle(self, vehicle_id: int) -> Vehicle:
        return self._get(Vehicle, vehicle_id)

    def vehicles(self) -> list[Vehicle]:
        return self._all(select(Vehicle).order_by(Vehicle.id))

    # -- missions -------------------------------------------------------------------------
    def add_mission(
        self, content: str, *, file_format: str = "plan", name: str | None = None
    ) -> MissionRecord:
        """Store mission ``content`` once: the same text returns the existing record."""
        sha256 = hashlib.sha256(content.encode("utf-8")).hexdigest()
        with self.session() as session:
            found = session.scalars(
                select(MissionRecord).where(MissionRecord.sha256 == sha256)
            ).one_or_none()
            if found is not None:
                return found
            record = MissionRecord(sha256=sha256, content=content, format=file_format, name=name)
            session.add(record)
            session.flush()
            return record

    def mission(self, mission_id: int) -> MissionRecord:
        return self._get(MissionRecord, mission_id)

    def mission_by_sha256(self, sha256: str) -> MissionRecord | None:
        with self.session() as session:
            query = select(MissionRecord).where(MissionRecord.sha256 == sha256)
            return session.scalars(query).one_or_none()

    def missions(self) -> list[MissionRecord]:
        return self._all(select(MissionRecord).order_by(MissionRecord.id))

    # -- assessments ----------------------------------------------------------------------
    def add_assessment(
        self,
        mission_id: int,
        *,
        risk: float,
        success_probability: float,
        threshold: float,
        verdict: Verdict | str,
        engine_version: str,
        result: dict[str, Any],
        risks: Iterable[RiskRow] = (),
        vehicle_id: int | None = None,
        operator: str | None = None,
    ) -> Assessment:
        """Store an assessment with its per-leg / cause / outcome breakdown."""
        assessment = Assessment(
            mission_id=mission_id,
            vehicle_id=vehicle_id,
            operator=operator,
            risk=float(risk),
            success_probability=float(success_probability),
            threshold=float(threshold),
            verdict=Verdict(verdict),
            engine_version=engine_version,
            result=result,
            reason=result.get("reason"),
            risks=[
                AssessmentRisk(
                    leg=row.leg, cause=row.cause, outcome=row.outcome, risk=float(row.risk)
                )
                for row in risks
            ],
        )
        with self.session() as session:
            session.add(assessment)
            session.flush()
            return assessment

    def assessment(self, assessment_id: int) -> Assessment:
        return self._get(Assessment, assessment_id)

    def assessments(
        self, *, mission_id: int | None = None, vehicle_id: int | None = None
    ) -> list[Assessment]:
        query = select(Assessment).order_by(Assessment.id)
        if mission_id is not None:
            query = query.where(Assessment.mission_id == mission_id)
        if vehicle_id is not None:
            query = query.where(Assessment.vehicle_id == vehicle_id)
        return self._all(query)

    def latest_assessment(self, mission_id: int) -> Assessment | None:
        with self.session() as session:
            query = (
                select(Assessment)
                .where(Assessment.mission_id == mission_id)
                .order_by(Assessment.id.desc())
                .limit(1)
            )
            return session.scalars(query).one_or_none()

    # -- gain sets ------------------------------------------------------------------------
    def add_gain_set(
        self,
        matrix: Sequence[Sequence[float]] | np.ndarray,
        *,
        origin: GainOrigin | str,
        cause: str,
        outcome: str | None = None,
        risk: float | None = None,
        assessment_id: int | None = None,
        vehicle_id: int | None = None,
        flight_id: int | None = None,
        details: dict[str, Any] | None = None,
    ) -> GainSet:
        """Store a 4 x 12 finite gain matrix with status ``computed``."""
        array = np.asarray(matrix, dtype=float)
        if array.shape != GAIN_SHAPE or not np.all(np.isfinite(array)):
            raise ValueError(
                f"gain matrix must be finite with shape {GAIN_SHAPE}, got {array.shape}"
            )
        gain_set = GainSet(
            matrix=array.tolist(),
            origin=GainOrigin(origin),
            cause=cause,
            outcome=outcome,
            risk=None if risk is None else float(risk),
            status=GainStatus.COMPUTED,
            assessment_id=assessment_id,
            vehicle_id=vehicle_id,
            flight_id=flight_id,
            details=details or {},
        )
        with self.session() as session:
            session.add(gain_set)
            session.flush()
            return gain_set

    def set_gain_status(
        self,
        gain_set_id: int,
        status: GainStatus | str,
        *,
        gain_id: int | None = None,
        details: dict[str, Any] | None = None,
    ) -> GainSet:
        """Record an upload outcome; ``details`` are merged into the stored ones."""
        with self.session() as session:
            gain_set = self._get_in(session, GainSet, gain_set_id)
            gain_set.status = GainStatus(status)
            if gain_id is not None:
                gain_set.gain_id = gain_id
            if details:
                gain_set.details = {**gain_set.details, **details}
            session.flush()
            return gain_set

    def gain_set(self, gain_set_id: int) -> GainSet:
        return self._get(GainSet, gain_set_id)

    def gain_sets(
        self,
        *,
        assessment_id: int | None = None,
        vehicle_id: int | None = None,
        flight_id: int | None = None,
    ) -> list[GainSet]:
        query = select(GainSet).order_by(GainSet.id)
        for column, value in (
            (GainSet.assessment_id, assessment_id),
            (GainSet.vehicle_id, vehicle_id),
            (GainSet.flight_id, flight_id),
        ):
            if value is not None:
                query = query.where(column == value)
        return self._all(query)

    # -- flights --------------------------------------------------------------------------
    def start_flight(self, vehicle_id: int, *, mission_id: int | None = None) -> Flight:
        with self.session() as session:
            flight = Flight(vehicle_id=vehicle_id, mission_id=mission_id)
            session.add(flight)
            session.flush()
            return flight

    def end_flight(self, flight_id: int, *, ended_at: datetime | None = None) -> Flight:
        with self.session() as session:
            flight = self._get_in(session, Flight, flight_id)
            flight.ended_at = ended_at or utc_now()
            session.flush()
            return flight

    def close_open_flights(self, vehicle_id: int) -> list[Flight]:
        """End the vehicle's flights left open by a service that died (kill -9, power cut).

        Each ends at the vehicle's last event since the flight started (the last moment the
        service knew of it), or at its start when there is none.
        """
        with self.session() as session:
            flights = session.scalars(
                select(Flight).where(Flight.vehicle_id == vehicle_id, Flight.ended_at.is_(None))
            ).all()
            for flight in flights:
                last = session.scalar(
                    select(func.max(Event.wall_time)).where(
                        Event.vehicle_id == vehicle_id, Event.wall_time >= flight.started_at
                    )
                )
                flight.ended_at = last or flight.started_at
            session.flush()
            return list(flights)

    def set_flight_mission(self, flight_id: int, mission_id: int) -> Flight:
        """Attach the mission to a flight that started without one (armed before the mission
        was synced, e.g. after a restart); a flight's known mission is never rewritten."""
        with self.session() as session:
            flight = self._get_in(session, Flight, flight_id)
            if flight.mission_id is None:
                flight.mission_id = mission_id
            session.flush()
            return flight

    def flight(self, flight_id: int) -> Flight:
        return self._get(Flight, flight_id)

    def flights(self, *, vehicle_id: int | None = None) -> list[Flight]:
        query = select(Flight).order_by(Flight.id)
        if vehicle_id is not None:
            query = query.where(Flight.vehicle_id == vehicle_id)
        return self._all(query)

    # -- events ---------------------------------------------------------------------------
    def record_event(
        self,
        kind: EventKind | str,
        *,
        vehicle_id: int | None = None,
        flight_id: int | None = None,
        details: dict[str, Any] | None = None,
        monotonic_s: float | None = None,
        wall_time: datetime | None = None,
    ) -> Event:
        """Append an event; the clocks default to now (``time.monotonic()``, UTC)."""
        event = Event(
            kind=EventKind(kind),
            vehicle_id=vehicle_id,
            flight_id=flight_id,
            details=details or {},
            monotonic_s=time.monotonic() if monotonic_s is None else monotonic_s,
            wall_time=wall_time or utc_now(),
        )
        with self.session() as session:
            session.add(event)
            session.flush()
        for listener in self._event_listeners:
            listener(event)
        return event

    def events(
        self,
        *,
        vehicle_id: int | None = None,
        flight_id: int | None = None,
        kinds: Iterable[EventKind | str] | None = None,
        after_id: int | None = None,
        limit: int | None = None,
    ) -> list[Event]:
        """Events in insertion order; ``after_id`` pages or tails the log."""
        query = select(Event).order_by(Event.id)
        if vehicle_id is not None:
            query = query.where(Event.vehicle_id == vehicle_id)
        if flight_id is not None:
            query = query.where(Event.flight_id == flight_id)
        if kinds is not None:
            query = query.where(Event.kind.in_([EventKind(kind) for kind in kinds]))
        if after_id is not None:
            query = query.where(Event.id > after_id)
        if limit is not None:
            query = query.limit(limit)
        return self._all(query)

    # -- batches --------------------------------------------------------------------------
    def start_batch(
        self,
        files: Sequence[tuple[str, str | None, str | None]],
        *,
        config: dict[str, Any] | None = None,
        operator: str | None = None,
        worker: str | None = None,
    ) -> AssessmentBatch:
        """A running batch of replica ``worker`` (``None``: a process no replica takes over)
        with one queued item per ``(file, sha256, text)``, in that order."""
        with self.session() as session:
            batch = AssessmentBatch(
                total=len(files),
                config=config or {},
                status=BatchStatus.RUNNING,
                operator=operator,
                worker=worker,
                items=[
                    BatchItem(file=file, sha256=sha256, content=text)
                    for file, sha256, text in files
                ],
            )
            session.add(batch)
            session.flush()
            return batch

    def start_batch_items(self, item_ids: Iterable[int]) -> None:
        """Mark queued items running (a worker took them)."""
        with self.session() as session:
            session.execute(
                update(BatchItem)
                .where(BatchItem.id.in_(list(item_ids)))
                .where(BatchItem.status == AssessmentStatus.QUEUED)
                .values(status=AssessmentStatus.RUNNING)
            )

    def finish_batch_item(
        self,
        item_id: int,
        *,
        verdict: Verdict | str | None = None,
        risk: float | None = None,
        error: str | None = None,
        assessment_id: int | None = None,
    ) -> BatchItem:
        """One mission's outcome: an assessment (``verdict``, ``risk``; status ``done``) or
        an ``error`` (status ``failed``)."""
        with self.session() as session:
            item = self._get_in(session, BatchItem, item_id)
            item.status = AssessmentStatus.DONE if error is None else AssessmentStatus.FAILED
            item.verdict = None if verdict is None else Verdict(verdict)
            item.risk = None if risk is None else float(risk)
            item.error, item.assessment_id = error, assessment_id
            session.flush()
            return item

    def finish_batch(
        self, batch_id: int, status: BatchStatus | str, *, error: str | None = None
    ) -> AssessmentBatch:
        """The batch ends; items it never finished fail with ``error``."""
        with self.session() as session:
            batch = self._get_in(session, AssessmentBatch, batch_id)
            batch.status, batch.finished_at = BatchStatus(status), utc_now()
            unfinished = (AssessmentStatus.QUEUED, AssessmentStatus.RUNNING)
            session.execute(
                update(BatchItem)
                .where(BatchItem.batch_id == batch_id, BatchItem.status.in_(unfinished))
                .values(status=AssessmentStatus.FAILED, error=error or "the batch stopped")
            )
            session.flush()
            session.refresh(batch)
            return batch

    def batch(self, batch_id: int) -> AssessmentBatch:
        """A batch with its items (in the order given)."""
        return self._get(AssessmentBatch, batch_id)

    def running_batches(self) -> list[AssessmentBatch]:
        """Batches still running that a replica runs (by whichever), oldest first."""
        query = select(AssessmentBatch).where(
            AssessmentBatch.status == BatchStatus.RUNNING, AssessmentBatch.worker.is_not(None)
        )
        with self.read() as session:
            return list(session.scalars(query.order_by(AssessmentBatch.id)))

    def claim_batch(self, batch_id: int, *, was: str | None, worker: str) -> bool:
        """Make ``worker`` the replica of a running batch if replica ``was`` (``None``: no
        replica) still has it (compare and set: of replicas claiming at once, one wins); its
        running items are queued again."""
        with self.session() as session:
            claimed = session.execute(
                update(AssessmentBatch)
                # == None is IS NULL
                .where(AssessmentBatch.id == batch_id, AssessmentBatch.worker == was)
                .where(AssessmentBatch.status == BatchStatus.RUNNING)
                .values(worker=worker)
            )
            if not cast(CursorResult[Any], claimed).rowcount:
                return False
            session.execute(
                update(BatchItem)
                .where(BatchItem.batch_id == batch_id)
                .where(BatchItem.status == AssessmentStatus.RUNNING)
                .values(status=AssessmentStatus.QUEUED)
            )
            return True

    # -- helpers --------------------------------------------------------------------------
    def _get(self, model: type[Row], row_id: int) -> Row:
        with self.read() as session:
            return self._get_in(session, model, row_id)

    @staticmethod
    def _get_in(session: Session, model: type[Row], row_id: int) -> Row:
        row = session.get(model, row_id)
        if row is None:
            raise NotFoundError(f"no {model.__tablename__} row with id {row_id}")
        return row

    def _all(self, query: Select[Any]) -> list[Row]:
        with self.read() as session:
            return list(session.scalars(query))

"""SQLAlchemy 2 models of everything the service must not lose across restarts.

The tables have no schema name: :func:`prreach_gcs.store.create_store` maps them into a schema
with ``schema_translate_map`` when asked, so tests share one PostgreSQL database safely.
Timestamps are stored timezone-aware in UTC; ``monotonic_s`` keeps the service's own clock
for latencies (it restarts at boot, so compare it only within one run).
"""

from __future__ import annotations

from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    JSON,
    DateTime,
    Enum,
    Float,
    ForeignKey,
    Integer,
    MetaData,
    String,
    Text,
    TypeDecorator,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from prreach_gcs.domain import GainStatus, Verdict

__all__ = [
    "Assessment",
    "AssessmentBatch",
    "AssessmentRisk",
    "AssessmentStatus",
    "Base",
    "BatchItem",
    "BatchStatus",
    "Event",
    "EventKind",
    "Flight",
    "GainOrigin",
    "GainSet",
    "GainStatus",
    "MissionRecord",
    "Vehicle",
    "VehicleLease",
    "Verdict",
    "utc_now",
]


def utc_now() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """Aware UTC datetimes on every backend (SQLite drops the zone; PostgreSQL keeps it)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"naive datetime {value!r}; pass an aware (UTC) datetime")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


JSONType = JSON().with_variant(JSONB(), "postgresql")


class EventKind(StrEnum):
    CONNECTED = "connected"
    DISCONNECTED = "disconnected"
    MISSION_CHANGED = "mission_changed"
    ASSESSED = "assessed"
    ARM_GRANTED = "arm_granted"
    ARM_DENIED = "arm_denied"
    HAZARD_DETECTED = "hazard_detected"
    SOLVE_STARTED = "solve_started"
    SOLVE_FINISHED = "solve_finished"
    FALLBACK_UPLOADED = "fallback_uploaded"
    UPLOADED = "uploaded"
    VERIFIED = "verified"
    REFUSED = "refused"
    RISK_TO_GO = "risk_to_go"  # the rest of the flight's risk with the old and the new gains
    LEASE_TAKEN = "lease_taken"  # this replica now commands the vehicle
    LEASE_LOST = "lease_lost"  # ... no longer (another replica may)
    CONTINGENCIES = "contingencies"  # continue / RTL / land / divert ranked by risk-to-go
    CONTINGENCY_COMMANDED = "contingency_commanded"  # an operator's choice and the answer
    FAILED = "failed"


class AssessmentStatus(StrEnum):
    QUEUED = "queued"  # submitted through the API, waiting for a worker
    RUNNING = "running"
    DONE = "done"  # the figures below are set
    FAILED = "failed"  # ``error`` says why


class GainOrigin(StrEnum):
    BASELINE = "baseline"  # the nominal LQR
    OFFLINE = "offline"  # PRR-offline, before flight
    ONLINE = "online"  # PRR-online, after a hazard appeared


class BatchStatus(StrEnum):
    RUNNING = "running"
    DONE = "done"  # every mission assessed or failed
    FAILED = "failed"  # the batch itself stopped (e.g. the scheduler went away)


def enum_column(kind: type[StrEnum]) -> Enum:
    # Stored as the lower-case value in a VARCHAR so new kinds need no ALTER TYPE.
    return Enum(
        kind,
        native_enum=False,
        length=32,
        values_callable=lambda members: [member.value for member in members],
        validate_strings=True,
    )


class Base(DeclarativeBase):
    metadata = MetaData(
        naming_convention={
            "ix": "ix_%(table_name)s_%(column_0_N_name)s",
            "uq": "uq_%(table_name)s_%(column_0_N_name)s",
            "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
            "pk": "pk_%(table_name)s",
        }
    )


class Vehicle(Base):
    """A vehicle, keyed by its link and MAVLink system id (``"udpin:0.0.0.0:14550#1"``)."""

    __tablename__ = "vehicles"

    id: Mapped[int] = mapped_column(primary_key=True)
    key: Mapped[str] = mapped_column(String(200), unique=True)
    system_id: Mapped[int] = mapped_column(Integer)
    component_id: Mapped[int] = mapped_column(Integer, default=1)
    name: Mapped[str | None] = mapped_column(String(200))
    operator: Mapped[str | None] = mapped_column(String(200), index=True)  # its organisation
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    last_seen_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)


class MissionRecord(Base):
    """A mission's content (``.plan`` JSON or WPL text), deduplicated by its sha256."""

    __tablename__ = "missions"

    id: Mapped[int] = mapped_column(primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    content: Mapped[str] = mapped_column(Text)
    format: Mapped[str] = mapped_column(String(16))
    name: Mapped[str | None] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)


class Assessment(Base):
    """One risk assessment of a mission (the whole JSON, plus queryable headline figures).

    The figures are ``None`` until ``status`` is ``done`` (an API submission is stored queued).
    """

    __tablename__ = "assessments"

    id: Mapped[int] = mapped_column(primary_key=True)
    mission_id: Mapped[int] = mapped_column(ForeignKey("missions.id"), index=True)
    vehicle_id: Mapped[int | None] = mapped_column(ForeignKey("vehicles.id"), index=True)
    operator: Mapped[str | None] = mapped_column(String(200), index=True)  # who submitted it
    status: Mapped[AssessmentStatus] = mapped_column(
        enum_column(AssessmentStatus), default=AssessmentStatus.DONE
    )
    # A submission's: the replica running it (its lease ``replica:<worker>`` says it lives)
    # and the options it is assessed with, so another replica can take it over.
    worker: Mapped[str | None] = mapped_column(String(200))
    options: Mapped[dict[str, Any] | None] = mapped_column(JSONType)
    error: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    risk: Mapped[float | None] = mapped_column(Float)
    success_probability: Mapped[float | None] = mapped_column(Float)
    threshold: Mapped[float] = mapped_column(Float)
    verdict: Mapped[Verdict | None] = mapped_column(enum_column(Verdict))
    engine_version: Mapped[str | None] = mapped_column(String(64))
    result: Mapped[dict[str, Any] | None] = mapped_column(JSONType)
    # The document's ``reason``, its own column so reads need not parse the document.
    reason: Mapped[str | None] = mapped_column(Text)
    risks: Mapped[list[AssessmentRisk]] = relationship(
        back_populates="assessment",
        cascade="all, delete-orphan",
        lazy="selectin",
        order_by="AssessmentRisk.id",
    )


class AssessmentRisk(Base):
    """Risk for one (leg, cause, outcome); ``leg`` is ``None`` for the whole mission."""

    __tablename__ = "assessment_risks"

    id: Mapped[int] = mapped_column(primary_key=True)
    assessment_id: Mapped[int] = mapped_column(ForeignKey("assessments.id"), index=True)
    leg: Mapped[int | None] = mapped_column(Integer)
    cause: Mapped[str] = mapped_column(String(32))
    outcome: Mapped[str] = mapped_column(String(32))
    risk: Mapped[float] = mapped_column(Float)
    assessment: Mapped[Assessment] = relationship(back_populates="risks")


class Flight(Base):
    """A flight of a vehicle (armed to disarmed), with the mission it flew."""

    __tablename__ = "flights"

    id: Mapped[int] = mapped_column(primary_key=True)
    vehicle_id: Mapped[int] = mapped_column(ForeignKey("vehicles.id"), index=True)
    mission_id: Mapped[int | None] = mapped_column(ForeignKey("missions.id"))
    started_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    ended_at: Mapped[datetime | None] = mapped_column(UTCDateTime)


class GainSet(Base):
    """A gain matrix ``K`` (4 x 12, ``u = -K x``) and what became of it."""

    __tablename__ = "gain_sets"

    id: Mapped[int] = mapped_column(primary_key=True)
    matrix: Mapped[list[list[float]]] = mapped_column(JSONType)
    origin: Mapped[GainOrigin] = mapped_column(enum_column(GainOrigin))
    cause: Mapped[str] = mapped_column(String(32))
    outcome: Mapped[str | None] = mapped_column(String(32))
    status: Mapped[GainStatus] = mapped_column(enum_column(GainStatus), default=GainStatus.COMPUTED)
    gain_id: Mapped[int | None] = mapped_column(Integer)  # PRR_GAIN_ID on the vehicle
    risk: Mapped[float | None] = mapped_column(Float)
    assessment_id: Mapped[int | None] = mapped_column(ForeignKey("assessments.id"), index=True)
    vehicle_id: Mapped[int | None] = mapped_column(ForeignKey("vehicles.id"), index=True)
    flight_id: Mapped[int | None] = mapped_column(ForeignKey("flights.id"), index=True)
    details: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now, onupdate=utc_now)


class Event(Base):
    """Something that happened, with both clocks: wall time for people, monotonic for latency."""

    __tablename__ = "events"

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[EventKind] = mapped_column(enum_column(EventKind), index=True)
    vehicle_id: Mapped[int | None] = mapped_column(ForeignKey("vehicles.id"), index=True)
    flight_id: Mapped[int | None] = mapped_column(ForeignKey("flights.id"), index=True)
    monotonic_s: Mapped[float] = mapped_column(Float)
    wall_time: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    details: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)


class VehicleLease(Base):
    """Which service replica commands a vehicle, until when (seconds on the database's clock).

    Replicas renew their leases well before ``expires_s``; a replica that dies stops renewing
    and another takes the vehicle once the lease has expired.  ``term`` counts hand-overs.
    """

    __tablename__ = "vehicle_leases"

    vehicle: Mapped[str] = mapped_column(String(200), primary_key=True)
    holder: Mapped[str] = mapped_column(String(200))
    term: Mapped[int] = mapped_column(Integer)
    acquired_s: Mapped[float] = mapped_column(Float)
    renewed_s: Mapped[float] = mapped_column(Float)
    expires_s: Mapped[float] = mapped_column(Float)


class AssessmentBatch(Base):
    """A batch of missions assessed together (``prreach-gcs assess-batch`` or the API)."""

    __tablename__ = "assessment_batches"

    id: Mapped[int] = mapped_column(primary_key=True)
    status: Mapped[BatchStatus] = mapped_column(
        enum_column(BatchStatus), default=BatchStatus.RUNNING
    )
    operator: Mapped[str | None] = mapped_column(String(200), index=True)  # who submitted it
    worker: Mapped[str | None] = mapped_column(String(200))  # the replica running it (API)
    total: Mapped[int] = mapped_column(Integer)
    config: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    items: Mapped[list[BatchItem]] = relationship(
        back_populates="batch", lazy="selectin", order_by="BatchItem.id"
    )


class BatchItem(Base):
    """One mission of a batch: queued, running, then its assessment or the one-line error
    that stopped it (``failed``)."""

    __tablename__ = "batch_items"

    id: Mapped[int] = mapped_column(primary_key=True)
    batch_id: Mapped[int] = mapped_column(ForeignKey("assessment_batches.id"), index=True)
    file: Mapped[str] = mapped_column(String(1000))
    sha256: Mapped[str | None] = mapped_column(String(64))
    content: Mapped[str | None] = mapped_column(Text)  # the text, for a replica taking over
    status: Mapped[AssessmentStatus] = mapped_column(
        enum_column(AssessmentStatus), default=AssessmentStatus.QUEUED
    )
    verdict: Mapped[Verdict | None] = mapped_column(enum_column(Verdict))
    risk: Mapped[float | None] = mapped_column(Float)
    error: Mapped[str | None] = mapped_column(Text)
    assessment_id: Mapped[int | None] = mapped_column(ForeignKey("assessments.id"))
    batch: Mapped[AssessmentBatch] = relationship(back_populates="items")

"""Read queries for the API: one organisation's view (or everyone's), filtered and paged.

A :class:`Scope` is who is asking: ``Scope(operator="acme")`` sees only the records of acme's
vehicles and acme's submissions; ``Scope()`` sees everything (regulators, admins).  Records
outside the scope are indistinguishable from missing ones (:class:`NotFoundError`).  Lists are
newest first and paged by keyset: ``before_id`` is the last id of the previous page.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from functools import lru_cache
from typing import Any, Generic, TypeVar, cast

import sqlalchemy as sa
from sqlalchemy import (
    ColumnElement,
    Select,
    Text,
    bindparam,
    exists,
    func,
    or_,
    select,
    text,
)

from prreach_gcs.store.access import AuditEntry
from prreach_gcs.store.models import (
    Assessment,
    AssessmentBatch,
    AssessmentRisk,
    AssessmentStatus,
    Base,
    BatchItem,
    Event,
    EventKind,
    Flight,
    GainSet,
    GainStatus,
    Vehicle,
    Verdict,
)
from prreach_gcs.store.store import NotFoundError, Store
from prreach_gcs.store.submissions import AssessmentArtifacts

__all__ = [
    "AssessmentRecord",
    "Page",
    "Scope",
    "VehicleExtras",
    "Window",
    "assessment_live_rows",
    "assessment_record",
    "batch_counts",
    "find",
    "latest_event_id",
    "list_page",
    "ping",
    "scoped",
    "tail_events",
    "vehicle_extras",
]

Row = TypeVar("Row", bound=Base)
T = TypeVar("T")


@dataclass(frozen=True)
class Scope:
    """Whose records a caller may see: one organisation's, or (``operator=None``) all."""

    operator: str | None = None


@dataclass(frozen=True)
class Window:
    """Which page of a list: ``limit`` rows with ids below ``before_id``, in a time range."""

    limit: int
    before_id: int | None = None
    since: datetime | None = None  # inclusive
    until: datetime | None = None


@dataclass(frozen=True)
class Page(Generic[T]):
    items: list[T]
    next_before_id: int | None  # pass as ``before_id`` for the next page; None at the end


def _org_vehicles(operator: str) -> Select[Any]:
    return select(Vehicle.id).where(Vehicle.operator == operator)


def _visible(model: type[Base], operator: str) -> ColumnElement[bool]:
    """The condition that a row of ``model`` belongs to organisation ``operator``."""
    if model is Vehicle:
        return Vehicle.operator == operator
    if model is AssessmentBatch:
        return AssessmentBatch.operator == operator
    if model is Assessment:
        return or_(
            Assessment.operator == operator, Assessment.vehicle_id.in_(_org_vehicles(operator))
        )
    if model is GainSet:
        own_assessments = select(Assessment.id).where(_visible(Assessment, operator))
        return or_(
            GainSet.vehicle_id.in_(_org_vehicles(operator)),
            GainSet.assessment_id.in_(own_assessments),
        )
    if model is AuditEntry:
        return AuditEntry.operator == operator
    if model in (Event, Flight):
        vehicle_id: ColumnElement[int] = cast(Any, model).vehicle_id
        return vehicle_id.in_(_org_vehicles(operator))
    raise TypeError(f"no organisation rule for {model.__name__}")


def _id(model: type[Base]) -> Any:
    return cast(Any, model).id  # every table here has an integer primary key ``id``


def scoped(query: Select[Any], model: type[Base], scope: Scope) -> Select[Any]:
    return query if scope.operator is None else query.where(_visible(model, scope.operator))


_TIME_COLUMN = {
    Vehicle: Vehicle.created_at,
    Assessment: Assessment.created_at,
    Event: Event.wall_time,
    Flight: Flight.started_at,
    GainSet: GainSet.created_at,
    AuditEntry: AuditEntry.at,
    AssessmentBatch: AssessmentBatch.created_at,
}


def find(store: Store, model: type[Row], row_id: int, scope: Scope) -> Row:
    """Row ``row_id`` of ``model`` if ``scope`` may see it, else :class:`NotFoundError`."""
    query = scoped(select(model).where(_id(model) == row_id), model, scope)
    with store.read() as session:
        row: Row | None = session.scalars(query).one_or_none()
    if row is None:
        raise _not_found(model, row_id)
    return row


def _not_found(model: type[Base], row_id: int) -> NotFoundError:
    return NotFoundError(f"no {model.__tablename__.rstrip('s').replace('_', ' ')} {row_id}")


@dataclass(frozen=True)
class AssessmentRecord:
    """An assessment as its detail view shows it, as Core rows (named as the models'
    attributes): the assessment without its document, its risk rows, its gain sets without
    their matrices, whether its artifacts are stored, and the document's JSON text as stored
    (served as is: parsing and re-encoding it was most of a read's cost)."""

    assessment: sa.Row[Any]
    risks: list[sa.Row[Any]]
    gain_sets: list[sa.Row[Any]]
    artifacts_ready: bool
    result_json: str | None


def _columns(model: type[Base], *left_out: str) -> list[sa.ColumnElement[Any]]:
    return [column for column in model.__table__.c if column.name not in left_out]


# The detail's statements, built once (a statement's cache key is computed per statement
# object); ``assessment_id`` is bound at execution.
_ASSESSMENT_ID: sa.BindParameter[int] = bindparam("assessment_id")
_DETAIL = select(
    *_columns(Assessment, "result", "options"),
    sa.cast(Assessment.result, Text).label("result_json"),
    exists().where(AssessmentArtifacts.assessment_id == Assessment.id).label("artifacts_ready"),
).where(Assessment.id == _ASSESSMENT_ID)
_RISKS = (
    select(*_columns(AssessmentRisk, "id", "assessment_id"))
    .where(AssessmentRisk.assessment_id == _ASSESSMENT_ID)
    .order_by(AssessmentRisk.id)
)
_GAIN_SETS = (
    select(*_columns(GainSet, "matrix"))
    .where(GainSet.assessment_id == _ASSESSMENT_ID)
    .order_by(GainSet.id)
)


# What of a done assessment's detail may still change: whether its artifacts are stored, and
# its gain sets (verified, uploaded, ...); with its status and creation time, which say whether
# the rest, immutable once done, is the one read before.  Read raw (``RawReads``), so the
# gain sets' ``details`` as text: PostgreSQL's driver would give a dict, which no key holds.
_LIVE = (
    select(
        Assessment.status,
        Assessment.created_at,
        _DETAIL.selected_columns.artifacts_ready,
        *[
            sa.cast(column, Text) if column.name == "details" else column
            for column in _GAIN_SETS.selected_columns
        ],
    )
    .select_from(sa.outerjoin(Assessment, GainSet, GainSet.assessment_id == Assessment.id))
    .where(Assessment.id == _ASSESSMENT_ID)
    .order_by(GainSet.id)
)


@lru_cache(maxsize=256)
def _live_statement(operator: str | None) -> Select[Any]:
    # One statement object per scope: raw reads compile each object once.
    return scoped(_LIVE, Assessment, Scope(operator))


def assessment_live_rows(store: Store, assessment_id: int, scope: Scope) -> tuple[Any, ...]:
    """What may change of assessment ``assessment_id``'s detail once it is done, as the
    driver's rows (compare them, don't read them), if ``scope`` may see it; else
    :class:`NotFoundError`.  One statement, outside a transaction."""
    rows = store.raw.rows(_live_statement(scope.operator), assessment_id=assessment_id)
    if not rows:
        raise _not_found(Assessment, assessment_id)
    return tuple(rows)


def assessment_record(store: Store, assessment_id: int, scope: Scope) -> AssessmentRecord:
    """Assessment ``assessment_id`` if ``scope`` may see it (else :class:`NotFoundError`):
    three Core statements in one read transaction."""
    bound = {"assessment_id": assessment_id}
    with store.reading() as connection:
        row = connection.execute(scoped(_DETAIL, Assessment, scope), bound).one_or_none()
        if row is None:
            raise _not_found(Assessment, assessment_id)
        risks = list(connection.execute(_RISKS, bound))
        gain_sets = list(connection.execute(_GAIN_SETS, bound))
    return AssessmentRecord(row, risks, gain_sets, bool(row.artifacts_ready), row.result_json)


# What no list view shows, left out of its rows: documents and matrices are the bulk of a row.
_LIST_LEFT_OUT: dict[type[Base], tuple[str, ...]] = {
    Assessment: ("result", "options"),
    GainSet: ("matrix",),
}


def list_page(
    store: Store,
    model: type[Row],
    scope: Scope,
    window: Window,
    *,
    operator: str | None = None,
    vehicle_id: int | None = None,
    flight_id: int | None = None,
    assessment_id: int | None = None,
    verdict: Verdict | None = None,
    status: AssessmentStatus | None = None,
    kinds: Sequence[EventKind] | None = None,
) -> Page[Row]:
    """One page of ``model``'s rows that ``scope`` may see, with the filters that apply to it.

    The rows are Core rows of ``model``'s table (a fifth of the cost of ORM objects), read by
    the same attribute names; they have no relationships, and no columns of
    ``_LIST_LEFT_OUT``."""
    table_id = _id(model)
    columns = _columns(model, *_LIST_LEFT_OUT.get(model, ()))
    query = scoped(select(*columns), model, scope).order_by(table_id.desc())
    query = query.limit(window.limit + 1)
    if window.before_id is not None:
        query = query.where(table_id < window.before_id)
    column = _TIME_COLUMN[model]
    if window.since is not None:
        query = query.where(column >= window.since)
    if window.until is not None:
        query = query.where(column < window.until)
    query = _filters(query, model, operator, vehicle_id, flight_id, assessment_id)
    if verdict is not None:
        query = query.where(Assessment.verdict == verdict)
    if status is not None:
        query = query.where(Assessment.status == status)
    if kinds:
        query = query.where(Event.kind.in_(list(kinds)))
    with store.reading() as connection:
        rows = cast(list[Row], list(connection.execute(query)))
    more = len(rows) > window.limit
    rows = rows[: window.limit]
    return Page(rows, cast(Any, rows[-1]).id if more else None)


def batch_counts(store: Store, batch_ids: Sequence[int]) -> dict[int, dict[str, int]]:
    """Each batch's item count per status (every status, zeros too), in one query."""
    counts = {i: dict.fromkeys((s.value for s in AssessmentStatus), 0) for i in batch_ids}
    query = (
        select(BatchItem.batch_id, BatchItem.status, func.count())
        .where(BatchItem.batch_id.in_(list(batch_ids)))
        .group_by(BatchItem.batch_id, BatchItem.status)
    )
    with store.reading() as connection:
        for batch_id, status, count in connection.execute(query):
            counts[batch_id][status.value] = count
    return counts


def _filters(
    query: Select[Any],
    model: type[Base],
    operator: str | None,
    vehicle_id: int | None,
    flight_id: int | None,
    assessment_id: int | None,
) -> Select[Any]:
    if operator is not None:
        query = query.where(_visible(model, operator))
    for name, value in (
        ("vehicle_id", vehicle_id),
        ("flight_id", flight_id),
        ("assessment_id", assessment_id),
    ):
        if value is not None:
            query = query.where(getattr(model, name) == value)
    return query


def tail_events(store: Store, scope: Scope, *, after_id: int, limit: int = 200) -> list[Event]:
    """Events newer than ``after_id`` that ``scope`` may see, oldest first (a live feed)."""
    query = scoped(select(Event), Event, scope).where(Event.id > after_id)
    with store.read() as session:
        return list(session.scalars(query.order_by(Event.id).limit(limit)))


def latest_event_id(store: Store) -> int:
    with store.read() as session:
        return session.scalars(select(Event.id).order_by(Event.id.desc()).limit(1)).first() or 0


@dataclass(frozen=True)
class VehicleExtras:
    """What a vehicle's view adds to its row: the gain set last verified on it and its
    latest risk-to-go event."""

    active_gain_set: GainSet | None = None
    risk_to_go: Event | None = None


def vehicle_extras(store: Store, vehicle_ids: Sequence[int]) -> dict[int, VehicleExtras]:
    """:class:`VehicleExtras` of every vehicle of ``vehicle_ids`` in two queries, however
    many vehicles (a list page must not cost queries per vehicle)."""
    ids = list(vehicle_ids)
    rank = (
        func.row_number()
        .over(
            partition_by=GainSet.vehicle_id,
            order_by=(GainSet.updated_at.desc(), GainSet.id.desc()),
        )
        .label("rank")
    )
    verified = (
        select(GainSet.id, rank)
        .where(GainSet.vehicle_id.in_(ids), GainSet.status == GainStatus.VERIFIED)
        .subquery()
    )
    gain_sets = select(GainSet).join(verified, GainSet.id == verified.c.id)
    latest = (
        select(func.max(Event.id))
        .where(Event.vehicle_id.in_(ids), Event.kind == EventKind.RISK_TO_GO)
        .group_by(Event.vehicle_id)
    )
    with store.read() as session:
        active = {g.vehicle_id: g for g in session.scalars(gain_sets.where(verified.c.rank == 1))}
        risks = {
            e.vehicle_id: e for e in session.scalars(select(Event).where(Event.id.in_(latest)))
        }
    return {i: VehicleExtras(active.get(i), risks.get(i)) for i in ids}


def ping(store: Store) -> None:
    """Raise :class:`sqlalchemy.exc.SQLAlchemyError` unless the database answers."""
    with store.engine.connect() as connection:
        connection.execute(text("SELECT 1"))

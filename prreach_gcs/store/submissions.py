"""Assessments submitted through the API (queued, running, done or failed) and artifacts.

A submission is an :class:`~prreach_gcs.store.models.Assessment` row from the start (so its id
answers at once); the worker fills in the figures with :func:`complete_assessment`.  The
GeoJSON and the plot of any assessment are kept beside it in :class:`AssessmentArtifacts`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, cast

from sqlalchemy import CursorResult, ForeignKey, LargeBinary, select, update
from sqlalchemy.orm import Mapped, mapped_column

from prreach_gcs.store.models import (
    Assessment,
    AssessmentRisk,
    AssessmentStatus,
    Base,
    JSONType,
    Verdict,
)
from prreach_gcs.store.store import NotFoundError, RiskRow, Store

__all__ = [
    "AssessmentArtifacts",
    "artifacts",
    "claim_submission",
    "complete_assessment",
    "queue_assessment",
    "save_artifacts",
    "set_assessment_status",
    "unfinished_submissions",
]


class AssessmentArtifacts(Base):
    """What an assessment looks like: GeoJSON (WGS84) and a PNG plot."""

    __tablename__ = "assessment_artifacts"

    assessment_id: Mapped[int] = mapped_column(ForeignKey("assessments.id"), primary_key=True)
    geometry: Mapped[dict[str, Any]] = mapped_column(JSONType)
    plot_png: Mapped[bytes | None] = mapped_column(LargeBinary)


def queue_assessment(
    store: Store,
    mission_id: int,
    *,
    threshold: float,
    operator: str | None,
    worker: str | None = None,
    options: dict[str, Any] | None = None,
) -> Assessment:
    """A queued submission, run by replica ``worker`` with ``options``."""
    record = Assessment(
        mission_id=mission_id,
        operator=operator,
        threshold=float(threshold),
        status=AssessmentStatus.QUEUED,
        worker=worker,
        options=options,
    )
    with store.session() as session:
        session.add(record)
        session.flush()
        return record


def set_assessment_status(
    store: Store, assessment_id: int, status: AssessmentStatus, *, error: str | None = None
) -> None:
    with store.session() as session:
        record = session.get(Assessment, assessment_id)
        if record is None:
            raise NotFoundError(f"no assessment {assessment_id}")
        record.status, record.error = status, error


def complete_assessment(
    store: Store,
    assessment_id: int,
    *,
    risk: float,
    success_probability: float,
    verdict: Verdict | str,
    engine_version: str,
    result: dict[str, Any],
    risks: Iterable[RiskRow],
) -> Assessment:
    """Fill in a queued or running assessment's figures; status ``done``."""
    with store.session() as session:
        record = session.get(Assessment, assessment_id)
        if record is None:
            raise NotFoundError(f"no assessment {assessment_id}")
        record.risk, record.success_probability = float(risk), float(success_probability)
        record.verdict, record.engine_version = Verdict(verdict), engine_version
        record.result, record.status = result, AssessmentStatus.DONE
        record.reason = result.get("reason")
        record.risks = [
            AssessmentRisk(leg=row.leg, cause=row.cause, outcome=row.outcome, risk=float(row.risk))
            for row in risks
        ]
        session.flush()
        return record


def save_artifacts(
    store: Store, assessment_id: int, *, geometry: dict[str, Any], plot_png: bytes | None
) -> AssessmentArtifacts:
    """Keep (or replace) what assessment ``assessment_id`` looks like."""
    with store.session() as session:
        found = session.get(AssessmentArtifacts, assessment_id)
        if found is None:
            found = AssessmentArtifacts(assessment_id=assessment_id)
            session.add(found)
        found.geometry, found.plot_png = geometry, plot_png
        session.flush()
        return found


def artifacts(store: Store, assessment_id: int) -> AssessmentArtifacts | None:
    with store.read() as session:
        query = select(AssessmentArtifacts).where(
            AssessmentArtifacts.assessment_id == assessment_id
        )
        return session.scalars(query).one_or_none()


def unfinished_submissions(store: Store) -> list[Assessment]:
    """Submissions still queued or running (by whichever replica), oldest first."""
    unfinished = (AssessmentStatus.QUEUED, AssessmentStatus.RUNNING)
    query = select(Assessment).where(
        Assessment.status.in_(unfinished), Assessment.vehicle_id.is_(None)
    )
    with store.read() as session:
        return list(session.scalars(query.order_by(Assessment.id)))


def claim_submission(store: Store, assessment_id: int, *, was: str | None, worker: str) -> bool:
    """Make ``worker`` the replica of an unfinished submission, queued again, if replica
    ``was`` still has it (compare and set: of replicas claiming at once, one wins)."""
    owner = Assessment.worker.is_(None) if was is None else Assessment.worker == was
    unfinished = (AssessmentStatus.QUEUED, AssessmentStatus.RUNNING)
    with store.session() as session:
        claimed = session.execute(
            update(Assessment)
            .where(Assessment.id == assessment_id, owner, Assessment.status.in_(unfinished))
            .values(worker=worker, status=AssessmentStatus.QUEUED)
        )
        return bool(cast(CursorResult[Any], claimed).rowcount)

"""Persistence (SQLAlchemy 2): SQLite file by default, PostgreSQL by URL."""

from prreach_gcs.store.access import ApiToken, AuditEntry, Role
from prreach_gcs.store.database import DEFAULT_URL, make_engine
from prreach_gcs.store.models import (
    Assessment,
    AssessmentBatch,
    AssessmentRisk,
    AssessmentStatus,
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
    VehicleLease,
    Verdict,
)
from prreach_gcs.store.store import (
    NotFoundError,
    RiskRow,
    Store,
    StoreUnavailableError,
    create_store,
)
from prreach_gcs.store.submissions import AssessmentArtifacts

__all__ = [
    "DEFAULT_URL",
    "ApiToken",
    "Assessment",
    "AssessmentArtifacts",
    "AssessmentBatch",
    "AssessmentRisk",
    "AssessmentStatus",
    "AuditEntry",
    "BatchItem",
    "BatchStatus",
    "Event",
    "EventKind",
    "Flight",
    "GainOrigin",
    "GainSet",
    "GainStatus",
    "MissionRecord",
    "NotFoundError",
    "RiskRow",
    "Role",
    "Store",
    "StoreUnavailableError",
    "Vehicle",
    "VehicleLease",
    "Verdict",
    "create_store",
    "make_engine",
]

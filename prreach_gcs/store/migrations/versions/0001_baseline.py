"""Baseline: the schema that ``Base.metadata.create_all`` made before migrations existed.

A database made that way has these tables and no ``alembic_version``;
:func:`prreach_gcs.store.migrate.upgrade` stamps it at this revision and carries on.

Revision ID: 0001
Revises:
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

UTC_DATETIME = sa.DateTime(timezone=True)
JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def _enum(name: str, *values: str) -> sa.Enum:
    return sa.Enum(*values, name=name, native_enum=False, length=32)


def _pk(table: str) -> sa.PrimaryKeyConstraint:
    return sa.PrimaryKeyConstraint("id", name=f"pk_{table}")


def _fk(table: str, column: str, target: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint([column], [f"{target}.id"], name=f"fk_{table}_{column}_{target}")


def _index(table: str, *columns: str) -> None:
    for column in columns:
        op.create_index(f"ix_{table}_{column}", table, [column])


def upgrade() -> None:
    op.create_table(
        "missions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("content", sa.Text(), nullable=False),
        sa.Column("format", sa.String(16), nullable=False),
        sa.Column("name", sa.String(200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        _pk("missions"),
        sa.UniqueConstraint("sha256", name="uq_missions_sha256"),
    )
    op.create_table(
        "vehicles",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("key", sa.String(200), nullable=False),
        sa.Column("system_id", sa.Integer(), nullable=False),
        sa.Column("component_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("last_seen_at", UTC_DATETIME, nullable=False),
        _pk("vehicles"),
        sa.UniqueConstraint("key", name="uq_vehicles_key"),
    )
    op.create_table(
        "assessments",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("mission_id", sa.Integer(), nullable=False),
        sa.Column("vehicle_id", sa.Integer(), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("risk", sa.Float(), nullable=False),
        sa.Column("success_probability", sa.Float(), nullable=False),
        sa.Column("threshold", sa.Float(), nullable=False),
        sa.Column("verdict", _enum("verdict", "accept", "reject"), nullable=False),
        sa.Column("engine_version", sa.String(64), nullable=False),
        sa.Column("result", JSON, nullable=False),
        _fk("assessments", "mission_id", "missions"),
        _fk("assessments", "vehicle_id", "vehicles"),
        _pk("assessments"),
    )
    _index("assessments", "mission_id", "vehicle_id")
    op.create_table(
        "flights",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("vehicle_id", sa.Integer(), nullable=False),
        sa.Column("mission_id", sa.Integer(), nullable=True),
        sa.Column("started_at", UTC_DATETIME, nullable=False),
        sa.Column("ended_at", UTC_DATETIME, nullable=True),
        _fk("flights", "mission_id", "missions"),
        _fk("flights", "vehicle_id", "vehicles"),
        _pk("flights"),
    )
    _index("flights", "vehicle_id")
    op.create_table(
        "assessment_risks",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("assessment_id", sa.Integer(), nullable=False),
        sa.Column("leg", sa.Integer(), nullable=True),
        sa.Column("cause", sa.String(32), nullable=False),
        sa.Column("outcome", sa.String(32), nullable=False),
        sa.Column("risk", sa.Float(), nullable=False),
        _fk("assessment_risks", "assessment_id", "assessments"),
        _pk("assessment_risks"),
    )
    _index("assessment_risks", "assessment_id")
    event_kinds = (
        "connected", "disconnected", "mission_changed", "assessed", "arm_granted",
        "arm_denied", "hazard_detected", "solve_started", "solve_finished",
        "fallback_uploaded", "uploaded", "verified", "refused", "risk_to_go", "failed",
    )  # fmt: skip
    op.create_table(
        "events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("kind", _enum("eventkind", *event_kinds), nullable=False),
        sa.Column("vehicle_id", sa.Integer(), nullable=True),
        sa.Column("flight_id", sa.Integer(), nullable=True),
        sa.Column("monotonic_s", sa.Float(), nullable=False),
        sa.Column("wall_time", UTC_DATETIME, nullable=False),
        sa.Column("details", JSON, nullable=False),
        _fk("events", "flight_id", "flights"),
        _fk("events", "vehicle_id", "vehicles"),
        _pk("events"),
    )
    _index("events", "flight_id", "kind", "vehicle_id")
    gain_statuses = ("computed", "uploaded", "verified", "refused", "failed")
    op.create_table(
        "gain_sets",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("matrix", JSON, nullable=False),
        sa.Column("origin", _enum("gainorigin", "baseline", "offline", "online"), nullable=False),
        sa.Column("cause", sa.String(32), nullable=False),
        sa.Column("outcome", sa.String(32), nullable=True),
        sa.Column("status", _enum("gainstatus", *gain_statuses), nullable=False),
        sa.Column("gain_id", sa.Integer(), nullable=True),
        sa.Column("risk", sa.Float(), nullable=True),
        sa.Column("assessment_id", sa.Integer(), nullable=True),
        sa.Column("vehicle_id", sa.Integer(), nullable=True),
        sa.Column("flight_id", sa.Integer(), nullable=True),
        sa.Column("details", JSON, nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("updated_at", UTC_DATETIME, nullable=False),
        _fk("gain_sets", "assessment_id", "assessments"),
        _fk("gain_sets", "flight_id", "flights"),
        _fk("gain_sets", "vehicle_id", "vehicles"),
        _pk("gain_sets"),
    )
    _index("gain_sets", "assessment_id", "flight_id", "vehicle_id")


def downgrade() -> None:
    for table in (
        "gain_sets", "events", "assessment_risks", "flights", "assessments", "vehicles",
        "missions",
    ):  # fmt: skip
        op.drop_table(table)

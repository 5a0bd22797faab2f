"""The API: tokens, audit log, owners of vehicles and assessments, queued assessments and
their artifacts.

Assessments stored before this revision were all complete, so the new ``status`` column
starts as ``done`` for them; the figures become nullable because a queued one has none yet.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16
"""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

UTC_DATETIME = sa.DateTime(timezone=True)
JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")
ASSESSMENT_STATUS = sa.Enum(
    "queued", "running", "done", "failed", name="assessmentstatus", native_enum=False, length=32
)
NOW_NULLABLE: dict[str, Any] = {
    "risk": sa.Float(),
    "success_probability": sa.Float(),
    "verdict": sa.String(32),
    "engine_version": sa.String(64),
    "result": JSON,
}


def upgrade() -> None:
    op.create_table(
        "api_tokens",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("token_sha256", sa.String(64), nullable=False),
        sa.Column(
            "role",
            sa.Enum("operator", "regulator", "admin", name="role", native_enum=False, length=32),
            nullable=False,
        ),
        sa.Column("operator", sa.String(200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("expires_at", UTC_DATETIME, nullable=True),
        sa.Column("revoked_at", UTC_DATETIME, nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_api_tokens"),
        sa.UniqueConstraint("name", name="uq_api_tokens_name"),
        sa.UniqueConstraint("token_sha256", name="uq_api_tokens_token_sha256"),
    )
    op.create_table(
        "audit_log",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("at", UTC_DATETIME, nullable=False),
        sa.Column("token_id", sa.Integer(), nullable=True),
        sa.Column("token_name", sa.String(200), nullable=True),
        sa.Column("role", sa.String(32), nullable=True),
        sa.Column("operator", sa.String(200), nullable=True),
        sa.Column("action", sa.String(200), nullable=False),
        sa.Column("status_code", sa.Integer(), nullable=False),
        sa.Column("details", JSON, nullable=False),
        sa.ForeignKeyConstraint(
            ["token_id"], ["api_tokens.id"], name="fk_audit_log_token_id_api_tokens"
        ),
        sa.PrimaryKeyConstraint("id", name="pk_audit_log"),
    )
    op.create_index("ix_audit_log_at", "audit_log", ["at"])
    op.create_table(
        "assessment_artifacts",
        sa.Column("assessment_id", sa.Integer(), nullable=False),
        sa.Column("geometry", JSON, nullable=False),
        sa.Column("plot_png", sa.LargeBinary(), nullable=True),
        sa.ForeignKeyConstraint(
            ["assessment_id"],
            ["assessments.id"],
            name="fk_assessment_artifacts_assessment_id_assessments",
        ),
        sa.PrimaryKeyConstraint("assessment_id", name="pk_assessment_artifacts"),
    )
    with op.batch_alter_table("assessments") as batch:
        batch.add_column(sa.Column("operator", sa.String(200), nullable=True))
        batch.add_column(
            sa.Column("status", ASSESSMENT_STATUS, nullable=False, server_default="done")
        )
        batch.add_column(sa.Column("error", sa.Text(), nullable=True))
        for column, kind in NOW_NULLABLE.items():
            batch.alter_column(column, existing_type=kind, nullable=True)
        batch.create_index("ix_assessments_operator", ["operator"])
    with op.batch_alter_table("vehicles") as batch:
        batch.add_column(sa.Column("operator", sa.String(200), nullable=True))
        batch.create_index("ix_vehicles_operator", ["operator"])


def downgrade() -> None:
    with op.batch_alter_table("vehicles") as batch:
        batch.drop_index("ix_vehicles_operator")
        batch.drop_column("operator")
    with op.batch_alter_table("assessments") as batch:
        batch.drop_index("ix_assessments_operator")
        for column, kind in NOW_NULLABLE.items():
            batch.alter_column(column, existing_type=kind, nullable=False)
        for column in ("error", "status", "operator"):
            batch.drop_column(column)
    op.drop_table("assessment_artifacts")
    op.drop_table("audit_log")
    op.drop_table("api_tokens")

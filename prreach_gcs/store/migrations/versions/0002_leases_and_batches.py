"""Vehicle leases (replicas share vehicles) and assessment batches.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

UTC_DATETIME = sa.DateTime(timezone=True)
JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    op.create_table(
        "vehicle_leases",
        sa.Column("vehicle", sa.String(200), nullable=False),
        sa.Column("holder", sa.String(200), nullable=False),
        sa.Column("term", sa.Integer(), nullable=False),
        sa.Column("acquired_s", sa.Float(), nullable=False),
        sa.Column("renewed_s", sa.Float(), nullable=False),
        sa.Column("expires_s", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("vehicle", name="pk_vehicle_leases"),
    )
    op.create_table(
        "assessment_batches",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column(
            "status",
            sa.Enum("running", "done", "failed", name="batchstatus", native_enum=False, length=32),
            nullable=False,
        ),
        sa.Column("operator", sa.String(200), nullable=True),
        sa.Column("total", sa.Integer(), nullable=False),
        sa.Column("config", JSON, nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("finished_at", UTC_DATETIME, nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_assessment_batches"),
    )
    op.create_index("ix_assessment_batches_operator", "assessment_batches", ["operator"])
    op.create_table(
        "batch_items",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("batch_id", sa.Integer(), nullable=False),
        sa.Column("file", sa.String(1000), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=True),
        sa.Column(
            "verdict",
            sa.Enum("accept", "reject", name="verdict", native_enum=False, length=32),
            nullable=True,
        ),
        sa.Column("risk", sa.Float(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("assessment_id", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(
            ["assessment_id"], ["assessments.id"], name="fk_batch_items_assessment_id_assessments"
        ),
        sa.ForeignKeyConstraint(
            ["batch_id"],
            ["assessment_batches.id"],
            name="fk_batch_items_batch_id_assessment_batches",
        ),
        sa.PrimaryKeyConstraint("id", name="pk_batch_items"),
    )
    op.create_index("ix_batch_items_batch_id", "batch_items", ["batch_id"])


def downgrade() -> None:
    op.drop_table("batch_items")
    op.drop_table("assessment_batches")
    op.drop_table("vehicle_leases")

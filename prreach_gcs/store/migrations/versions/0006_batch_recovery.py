"""A batch names the replica running it and keeps each mission's text, so that when that
replica dies another can take the batch over and run the missions it left.

Batches stored before this revision name no replica (nobody takes them over).

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("assessment_batches") as batch:
        batch.add_column(sa.Column("worker", sa.String(200), nullable=True))
    with op.batch_alter_table("batch_items") as batch:
        batch.add_column(sa.Column("content", sa.Text(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("batch_items") as batch:
        batch.drop_column("content")
    with op.batch_alter_table("assessment_batches") as batch:
        batch.drop_column("worker")

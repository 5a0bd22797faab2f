"""An assessment's ``reason`` (why the verdict is reject whatever the risk, e.g. "outside the
hazard map") gets its own column: the API's detail read parsed the whole stored document on
every request to find it.  Stored documents fill it in (backfill); those without one leave
it null.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None

JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    with op.batch_alter_table("assessments") as batch:
        batch.add_column(sa.Column("reason", sa.Text(), nullable=True))
    assessments = sa.table(
        "assessments", sa.column("id", sa.Integer), sa.column("result", JSON),
        sa.column("reason", sa.Text),
    )  # fmt: skip
    connection = op.get_bind()
    stored = connection.execute(
        sa.select(assessments.c.id, assessments.c.result).where(assessments.c.result.is_not(None))
    )
    reasons = [
        {"row_id": row_id, "reason": str(document["reason"])}
        for row_id, document in stored
        if isinstance(document, dict) and document.get("reason") is not None
    ]
    if reasons:
        connection.execute(
            assessments.update()
            .where(assessments.c.id == sa.bindparam("row_id"))
            .values(reason=sa.bindparam("reason")),
            reasons,
        )


def downgrade() -> None:
    with op.batch_alter_table("assessments") as batch:
        batch.drop_column("reason")

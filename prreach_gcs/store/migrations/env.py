"""Alembic environment: runs on the connection that :func:`prreach_gcs.store.migrate.upgrade`
hands over (in its transaction, under its lock), or on ``sqlalchemy.url`` for ``alembic`` CLI
use during development (``alembic -x url=... revision --autogenerate``)."""

from __future__ import annotations

from alembic import context
from sqlalchemy import Connection, create_engine

from prreach_gcs.store.models import Base

config = context.config
connection = config.attributes.get("connection")


def run(bound: Connection) -> None:
    context.configure(
        connection=bound,
        target_metadata=Base.metadata,
        render_as_batch=True,  # SQLite alters tables by copy-and-move
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()


if connection is not None:
    run(connection)
else:
    url = context.get_x_argument(as_dictionary=True).get("url", "sqlite:///prreach-gcs.db")
    with create_engine(url).begin() as opened:
        run(opened)

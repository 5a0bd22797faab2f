"""Schema migrations with Alembic; the scripts ship inside the package (``migrations/``).

:func:`upgrade` brings any database to the newest revision: an empty one, one at an older
revision, and one that ``Base.metadata.create_all`` made before migrations existed (it has the
baseline's tables and no ``alembic_version``, so it is stamped at the baseline first).  The
whole upgrade runs in one transaction under a lock, so replicas starting together on one
PostgreSQL do not race: the first migrates, the others then find nothing to do.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, Engine, inspect, text

__all__ = ["BASELINE_REVISION", "current_revision", "head_revision", "upgrade"]

MIGRATIONS = Path(__file__).with_name("migrations")
BASELINE_REVISION = "0001"
BASELINE_TABLE = "vehicles"  # present in every database create_all made
# Key of the PostgreSQL advisory lock held while migrating (any constant unique to us).
MIGRATION_LOCK_KEY = 0x5052_5245_4143_48


def _config(connection: Connection | None = None) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.attributes["connection"] = connection
    return config


def head_revision() -> str:
    head = ScriptDirectory.from_config(_config()).get_current_head()
    if head is None:
        raise RuntimeError(f"no migration scripts under {MIGRATIONS}")
    return head


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at (``None``: never migrated)."""
    with engine.connect() as connection:
        _enter_schema(connection)
        return MigrationContext.configure(connection).get_current_revision()


def upgrade(engine: Engine, revision: str = "head") -> str | None:
    """Migrate the database of ``engine`` to ``revision``; returns the revision it is at."""
    with (
        engine.connect() as connection,
        _sqlite_foreign_keys_off(connection),
        connection.begin(),
    ):
        if connection.dialect.name == "postgresql":
            connection.execute(
                text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK_KEY}
            )
        _enter_schema(connection)
        config = _config(connection)
        context = MigrationContext.configure(connection)
        if context.get_current_revision() is None and inspect(connection).has_table(BASELINE_TABLE):
            command.stamp(config, BASELINE_REVISION)
        command.upgrade(config, revision)
        _check_foreign_keys(connection)
        return MigrationContext.configure(connection).get_current_revision()


@contextmanager
def _sqlite_foreign_keys_off(connection: Connection) -> Iterator[None]:
    # SQLite alters a table by copying it and dropping the original, which other tables'
    # foreign keys point at; SQLite's advice is to switch the checks off (possible only
    # outside a transaction) and run foreign_key_check before committing.
    if connection.dialect.name != "sqlite":
        yield
        return
    driver = connection.connection.driver_connection
    if driver is None:
        raise RuntimeError("the SQLite connection is closed")
    driver.execute("PRAGMA foreign_keys=OFF")
    try:
        yield
    finally:
        driver.execute("PRAGMA foreign_keys=ON")


def _check_foreign_keys(connection: Connection) -> None:
    if connection.dialect.name == "sqlite":
        broken = connection.exec_driver_sql("PRAGMA foreign_key_check").all()
        if broken:
            raise RuntimeError(f"migration would break foreign keys: {broken[:5]}")


def _enter_schema(connection: Connection) -> None:
    # A store in a PostgreSQL schema (schema_translate_map {None: schema}) migrates inside it:
    # unqualified names, Alembic's version table and the inspector all follow search_path.
    schema = (connection.get_execution_options().get("schema_translate_map") or {}).get(None)
    if schema is not None:
        connection.execute(text(f'SET LOCAL search_path TO "{schema}"'))

"""Alembic migrations on SQLite and PostgreSQL: from empty, from the pre-migration schema
(``create_all``) holding records, and the command line."""

from __future__ import annotations

import subprocess
import sys

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import MetaData, func, select

from prreach_gcs.store import Store, make_engine
from prreach_gcs.store.migrate import (
    BASELINE_REVISION,
    _enter_schema,
    current_revision,
    head_revision,
    upgrade,
)
from prreach_gcs.store.models import Base, VehicleLease
from tests.store.test_store import populate

# The tables ``create_all`` made before migrations existed: revision 0001's schema.
PRE_MIGRATION_TABLES = (
    "vehicles", "missions", "assessments", "assessment_risks", "flights", "gain_sets", "events",
)  # fmt: skip


def schema_differences(engine, metadata: MetaData) -> list:
    with engine.connect() as connection:
        _enter_schema(connection)
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        return [
            diff
            for diff in compare_metadata(context, metadata)
            if not (diff[0] == "remove_table" and diff[1].name == "alembic_version")
        ]


def snapshot(engine) -> dict[str, list[tuple]]:
    """Every row of every pre-migration table, in primary-key order."""
    with engine.connect() as connection:
        return {
            name: [
                tuple(row)
                for row in connection.execute(select(table).order_by(*table.primary_key.columns))
            ]
            for name, table in Base.metadata.tables.items()
            if name in PRE_MIGRATION_TABLES
        }


def test_an_empty_database_migrates_to_exactly_the_models(empty_database):
    url, schema = empty_database
    engine = make_engine(url, schema=schema)
    try:
        assert current_revision(engine) is None
        assert upgrade(engine) == head_revision()
        assert schema_differences(engine, Base.metadata) == []
        assert upgrade(engine) == head_revision()  # a second run changes nothing
    finally:
        engine.dispose()


def test_the_baseline_is_the_pre_migration_schema(empty_database):
    url, schema = empty_database
    engine = make_engine(url, schema=schema)
    old = MetaData()
    for name in PRE_MIGRATION_TABLES:
        Base.metadata.tables[name].to_metadata(old)
    try:
        assert upgrade(engine, BASELINE_REVISION) == BASELINE_REVISION
        assert schema_differences(engine, old) == []
    finally:
        engine.dispose()


def test_a_pre_migration_database_with_records_upgrades_and_loses_none(empty_database):
    url, schema = empty_database
    engine = make_engine(url, schema=schema)
    try:
        Base.metadata.create_all(
            engine, tables=[Base.metadata.tables[n] for n in PRE_MIGRATION_TABLES]
        )
        legacy = Store(engine)
        populate(legacy)
        populate(legacy)  # a second vehicle flight, the same mission deduplicated
        before = snapshot(engine)
        assert sum(map(len, before.values())) > 10

        assert legacy.upgrade() == head_revision()
        assert snapshot(engine) == before
        assert schema_differences(engine, Base.metadata) == []
        # The new tables work next to the old records.
        with legacy.session() as session:
            assert session.scalar(select(func.count()).select_from(VehicleLease)) == 0
        assert len(legacy.events()) == 2
    finally:
        engine.dispose()


def test_db_upgrade_command(tmp_path):
    database = tmp_path / "cli.db"
    command = [sys.executable, "-m", "prreach_gcs.cli", "db", "upgrade", "--db", str(database)]
    first = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert first.returncode == 0, first.stderr
    assert first.stdout.strip() == f"database at revision {head_revision()}"
    engine = make_engine(str(database))
    try:
        assert current_revision(engine) == head_revision()
    finally:
        engine.dispose()


@pytest.mark.parametrize("url", ["postgresql+psycopg://nobody@127.0.0.1:1/none"])
def test_db_upgrade_reports_an_unreachable_database_in_one_line(url):
    command = [sys.executable, "-m", "prreach_gcs.cli", "db", "upgrade", "--db", url]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("prreach-gcs db upgrade: error:") and "127.0.0.1" in line

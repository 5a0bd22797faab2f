"""Alembic migrations on SQLite and PostgreSQL: from empty, from the schema ``create_all``
made before migrations (frozen in ``data/``) holding records, and the command line."""

from __future__ import annotations

import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import BLANK_SCHEMA, Engine, MetaData, select

from prreach_gcs.store import make_engine
from prreach_gcs.store.migrate import (
    BASELINE_REVISION,
    _enter_schema,
    current_revision,
    head_revision,
    upgrade,
)
from prreach_gcs.store.models import Base
from tests.conftest import drop_schema

DATA = Path(__file__).with_name("data")
NOW = datetime(2026, 12, 1, 12, 0, tzinfo=UTC)


def schema_differences(engine: Engine, metadata: MetaData) -> list:
    with engine.connect() as connection:
        _enter_schema(connection)
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        return [
            diff
            for diff in compare_metadata(context, metadata)
            if not (diff[0] == "remove_table" and diff[1].name == "alembic_version")
        ]


def create_pre_migration_schema(engine: Engine) -> None:
    lines = (DATA / f"pre_migration_{engine.dialect.name}.sql").read_text().splitlines()
    script = "\n".join(line for line in lines if not line.startswith("--"))
    with engine.begin() as connection:
        _enter_schema(connection)
        for statement in filter(str.strip, script.split(";\n")):
            connection.exec_driver_sql(statement)


def reflect(engine: Engine) -> MetaData:
    """The tables as the database has them, without a schema name (as the models have)."""
    reflected, metadata = MetaData(), MetaData()
    with engine.connect() as connection:
        _enter_schema(connection)
        schema = None
        if engine.dialect.name == "postgresql":
            schema = connection.exec_driver_sql("SELECT current_schema()").scalar_one()
        reflected.reflect(connection, schema=schema)
    for table in reflected.tables.values():
        if table.name != "alembic_version":
            table.to_metadata(metadata, schema=None, referred_schema_fn=lambda *_: BLANK_SCHEMA)
    return metadata


def insert_records(engine: Engine, tables: MetaData) -> None:
    """Rows in every table, linked as the service links them, in the old schema."""
    t = tables.tables
    rows = [
        ("vehicles", dict(id=1, key="udpin:0.0.0.0:14550#1", system_id=1, component_id=1,
                          name="sim-0", created_at=NOW, last_seen_at=NOW)),
        ("missions", dict(id=1, sha256="a" * 64, content='{"fileType": "Plan"}', format="plan",
                          name="hop.plan", created_at=NOW)),
        ("missions", dict(id=2, sha256="b" * 64, content="QGC WPL 110\n", format="wpl",
                          name=None, created_at=NOW)),
        ("assessments", dict(id=1, mission_id=1, vehicle_id=1, created_at=NOW, risk=0.012,
                             success_probability=0.988, threshold=0.02, verdict="accept",
                             engine_version="0.1.0", result={"legs": [{"risk": 0.004}]})),
        ("assessments", dict(id=2, mission_id=2, vehicle_id=None, created_at=NOW, risk=0.5,
                             success_probability=0.5, threshold=0.001, verdict="reject",
                             engine_version="0.1.0",
                             result={"legs": [], "reason": "outside the hazard map"})),
        ("assessment_risks", dict(id=1, assessment_id=1, leg=0, cause="wind",
                                  outcome="person", risk=0.004)),
        ("assessment_risks", dict(id=2, assessment_id=1, leg=None, cause="rotor",
                                  outcome="building", risk=0.01)),
        ("flights", dict(id=1, vehicle_id=1, mission_id=1, started_at=NOW, ended_at=NOW)),
        ("gain_sets", dict(id=1, matrix=[[0.5] * 12] * 4, origin="offline", cause="wind",
                           outcome="person", status="verified", gain_id=7, risk=0.003,
                           assessment_id=1, vehicle_id=1, flight_id=1, details={"v": 1},
                           created_at=NOW, updated_at=NOW)),
        ("events", dict(id=1, kind="hazard_detected", vehicle_id=1, flight_id=1,
                        monotonic_s=123.25, wall_time=NOW, details={"cause": "wind"})),
    ]  # fmt: skip
    with engine.begin() as connection:
        for table, values in rows:
            connection.execute(t[table].insert().values(**values))


def snapshot(engine: Engine, tables: MetaData) -> dict[str, list[tuple]]:
    """Every row of ``tables``, over their columns only, in primary-key order."""
    live = reflect(engine)
    with engine.connect() as connection:
        _enter_schema(connection)
        return {
            name: [
                tuple(row)
                for row in connection.execute(
                    select(*(live.tables[name].c[c.name] for c in table.columns)).order_by(
                        *(live.tables[name].c[c.name] for c in table.primary_key.columns)
                    )
                )
            ]
            for name, table in tables.tables.items()
        }


def reasons(engine: Engine) -> list[tuple]:
    """``(id, reason)`` of every assessment, by id (the column revision 0005 added)."""
    assessments = reflect(engine).tables["assessments"]
    with engine.connect() as connection:
        _enter_schema(connection)
        query = select(assessments.c.id, assessments.c.reason).order_by(assessments.c.id)
        return [tuple(row) for row in connection.execute(query)]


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


def test_the_baseline_revision_is_the_pre_migration_schema(empty_database, tmp_path):
    url, schema = empty_database
    engine = make_engine(url, schema=schema)
    if schema is None:
        legacy_engine = make_engine(f"sqlite:///{tmp_path / 'legacy.db'}")
    else:
        legacy_engine = make_engine(url, schema=schema + "_legacy")
    try:
        create_pre_migration_schema(legacy_engine)
        assert upgrade(engine, BASELINE_REVISION) == BASELINE_REVISION
        assert schema_differences(engine, reflect(legacy_engine)) == []
    finally:
        engine.dispose()
        legacy_engine.dispose()
        if schema is not None:
            drop_schema(schema + "_legacy")


def test_a_pre_migration_database_with_records_upgrades_and_loses_none(empty_database):
    url, schema = empty_database
    engine = make_engine(url, schema=schema)
    try:
        create_pre_migration_schema(engine)
        old_tables = reflect(engine)
        insert_records(engine, old_tables)
        before = snapshot(engine, old_tables)
        assert sum(map(len, before.values())) == 10

        assert upgrade(engine) == head_revision()
        assert snapshot(engine, old_tables) == before
        assert schema_differences(engine, Base.metadata) == []
        assert reasons(engine) == [(1, None), (2, "outside the hazard map")]  # backfilled
    finally:
        engine.dispose()


def test_a_migrated_store_reads_the_old_records(empty_database):
    from prreach_gcs.store import AssessmentStatus, Store

    url, schema = empty_database
    engine = make_engine(url, schema=schema)
    try:
        create_pre_migration_schema(engine)
        insert_records(engine, reflect(engine))
        store = Store(engine)
        store.upgrade()
        first = store.assessment(1)
        assert (first.status, first.risk, first.verdict.value) == (
            AssessmentStatus.DONE, 0.012, "accept",
        )  # fmt: skip
        assert [e.details for e in store.events()] == [{"cause": "wind"}]
        assert store.gain_set(1).gain_id == 7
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


def test_db_upgrade_reports_an_unreachable_database_in_one_line():
    url = "postgresql+psycopg://nobody@127.0.0.1:1/none"
    command = [sys.executable, "-m", "prreach_gcs.cli", "db", "upgrade", "--db", url]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("prreach-gcs db upgrade: error:") and "127.0.0.1" in line

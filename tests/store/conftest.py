"""Store fixtures: SQLite always; the real PostgreSQL server too when one answers at the
default URL, or always when ``PRREACH_TEST_POSTGRES_URL`` names one (then an unreachable server
fails the tests). Without a server the tests marked ``postgres`` are deselected at collection,
with the reason printed: they are not run, and not counted as skipped passes.

PostgreSQL runs share one database, so each test gets its own schema, dropped afterwards.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import sqlalchemy

from prreach_gcs.store import Store, create_store

POSTGRES_ENV = "PRREACH_TEST_POSTGRES_URL"
POSTGRES_URL = os.environ.get(POSTGRES_ENV, "postgresql+psycopg://postgres@127.0.0.1:5432/test")


def postgres_unavailable_reason() -> str | None:
    engine = sqlalchemy.create_engine(POSTGRES_URL, connect_args={"connect_timeout": 3})
    try:
        with engine.connect() as connection:
            connection.execute(sqlalchemy.text("SELECT 1"))
    except Exception as error:  # any failure to connect means "no server for these tests"
        return f"no PostgreSQL server at {POSTGRES_URL}: {type(error).__name__}: {error}"
    finally:
        engine.dispose()
    return None


def drop_schema(schema: str) -> None:
    engine = sqlalchemy.create_engine(POSTGRES_URL)
    with engine.begin() as connection:
        connection.execute(sqlalchemy.text(f'DROP SCHEMA IF EXISTS "{schema}" CASCADE'))
    engine.dispose()


StoreFactory = Callable[[], Store]


@contextmanager
def opener(kind: str, tmp_path: Path) -> Iterator[StoreFactory]:
    """A function that opens (or reopens) one database; every store is disposed after."""
    opened: list[Store] = []
    if kind == "sqlite":
        url, schema = f"sqlite:///{tmp_path / 'prreach.db'}", None
    else:
        url, schema = POSTGRES_URL, f"prreach_test_{uuid.uuid4().hex[:12]}"

    def factory() -> Store:
        store = create_store(url, schema=schema)
        opened.append(store)
        return store

    try:
        yield factory
    finally:
        for store in opened:
            store.dispose()
        if schema is not None:
            drop_schema(schema)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    wanted = [item for item in items if item.get_closest_marker("postgres")]
    reason = None if POSTGRES_ENV in os.environ or not wanted else postgres_unavailable_reason()
    if reason:
        config.hook.pytest_deselected(items=wanted)
        items[:] = [item for item in items if not item.get_closest_marker("postgres")]
        config.issue_config_time_warning(
            pytest.PytestWarning(f"{len(wanted)} PostgreSQL tests deselected: {reason}"), 2
        )


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def open_store(request, tmp_path) -> Iterator[StoreFactory]:
    with opener(request.param, tmp_path) as factory:
        yield factory


@pytest.fixture
def store(open_store: StoreFactory) -> Store:
    return open_store()


@pytest.fixture
def postgres_store(tmp_path) -> Iterator[Store]:
    with opener("postgresql", tmp_path) as factory:
        yield factory()

"""Fixtures shared by every test folder: simulators on free SITL instances (see
``sim.harness``), always stopped, and ground-station links to them; stores on SQLite always
and on the real PostgreSQL server when one answers.

PostgreSQL runs share one database, so each test gets its own schema, dropped afterwards.
``PRREACH_TEST_POSTGRES_URL`` overrides the server's URL.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import sqlalchemy

from prreach_gcs.link import MavlinkEndpoint, wait_for
from prreach_gcs.store import Store, create_store
from sim.harness import SimPool, SimProcess

GCS_SYSID, GCS_COMPID = 255, 190


@pytest.fixture
def sims(tmp_path) -> Iterator[SimPool]:
    pool = SimPool(tmp_path)
    yield pool
    pool.close()


@pytest.fixture
def gcs_link() -> Iterator[Callable[..., MavlinkEndpoint]]:
    """Open a link on a simulator's GCS port, once its first HEARTBEAT has arrived."""
    with contextlib.ExitStack() as links:

        def open_link(sim: SimProcess, sysid: int = GCS_SYSID) -> MavlinkEndpoint:
            link = links.enter_context(
                MavlinkEndpoint(
                    sim.ports["gcs_client"],
                    ("127.0.0.1", sim.ports["gcs_vehicle"]),
                    sysid=sysid,
                    compid=GCS_COMPID,
                )
            )
            assert wait_for(link, lambda m: m.name == "HEARTBEAT", 15.0), sim.log_text()
            return link

        yield open_link


POSTGRES_URL = os.environ.get(
    "PRREACH_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)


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
        reason = postgres_unavailable_reason()
        if reason:
            pytest.skip(reason)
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


@pytest.fixture(scope="session")
def db_opener() -> Callable[[str, Path], contextlib.AbstractContextManager[StoreFactory]]:
    """:func:`opener` itself, for fixtures of a wider scope than ``open_store``."""
    return opener

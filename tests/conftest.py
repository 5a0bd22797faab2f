"""Fixtures shared by every test folder: simulators on free SITL instances (see
``sim.harness``), always stopped, and ground-station links to them."""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Callable, Iterator

import pytest
import sqlalchemy

from prreach_gcs.link import MavlinkEndpoint, wait_for
from sim.harness import SimPool, SimProcess
from tests.store.conftest import POSTGRES_URL, postgres_unavailable_reason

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


@pytest.fixture
def postgres_database() -> Iterator[str]:
    """The URL of a new database on the PostgreSQL server, dropped afterwards (for processes
    that take a URL, where a schema of the shared database will not do)."""
    reason = postgres_unavailable_reason()
    if reason:
        pytest.skip(reason)
    name = f"prreach_test_{uuid.uuid4().hex[:10]}"
    admin = sqlalchemy.create_engine(POSTGRES_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.exec_driver_sql(f'CREATE DATABASE "{name}"')
    try:
        yield sqlalchemy.engine.make_url(POSTGRES_URL).set(database=name).render_as_string(False)
    finally:
        with admin.connect() as connection:
            connection.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.dispose()

"""Fixtures shared by every test folder: simulators on free SITL instances (see
``sim.harness``), always stopped, and ground-station links to them; the data sets the map
tests run on; stores on SQLite and PostgreSQL; and the rule that a skipped test fails the run.

Data sets: the committed fixture ``tests/data`` always, and the full shared data directory
(``$PRREACH_DATA_DIR``, else ``../shared/data`` beside the repository) in addition where it
exists. Tests take the ``data`` fixture and run once per data set present; a data set that is
absent yields no parameter, never a skip.

Stores: SQLite always; the real PostgreSQL server too when one answers at the
default URL, or always when ``PRREACH_TEST_POSTGRES_URL`` names one (then an unreachable server
fails the tests). Without a server the tests marked ``postgres`` are deselected at collection,
with the reason printed: they are not run, and not counted as skipped passes.

PostgreSQL runs share one database, so each test gets its own schema, dropped afterwards.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
import sqlalchemy

from prreach_gcs.link import MavlinkEndpoint, wait_for
from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.registry import DATA_ENV
from prreach_gcs.service.assessment_config import AssessmentConfig
from prreach_gcs.store import Store, create_store
from sim.harness import SimPool, SimProcess

GCS_SYSID, GCS_COMPID = 255, 190
REPO_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class DataSet:
    """A data directory laid out like ``../shared/data``, with what its README states."""

    name: str
    root: Path
    building_box: tuple[float, float, float, float]  # lon/lat box its OSM layer is complete in
    block_groups: int
    total_pop: int
    zero_pop_groups: int
    median_density_km2: tuple[float, float]
    max_density_km2: tuple[float, float]
    water_surplus: float  # people a density over the whole outline adds, relative, at most
    osm_buildings: int  # after the degenerate footprint is dropped
    osm_parking: int
    osm_repaired: str
    osm_dropped: str
    li_buildings: int
    building_coverage: float  # of building_box


FIXTURE = DataSet(
    name="fixture",
    root=REPO_ROOT / "tests" / "data",
    building_box=(-75.1665, 39.9475, -75.1575, 39.9535),  # scripts/build_test_fixture.py
    block_groups=57,
    total_pop=55_492,
    zero_pop_groups=7,
    median_density_km2=(10_000, 12_000),
    max_density_km2=(30_000, 33_000),
    water_surplus=0.042,
    osm_buildings=424,
    osm_parking=24,
    osm_repaired="feature 341",
    osm_dropped="feature 0",
    li_buildings=168,
    building_coverage=0.52,
)

FULL = DataSet(
    name="full",
    root=Path(os.environ.get(DATA_ENV) or REPO_ROOT.parent / "shared" / "data"),
    building_box=phl.CENTER_CITY_EAST_LONLAT,
    block_groups=1338,
    total_pop=1_593_208,
    zero_pop_groups=64,
    median_density_km2=(7_000, 9_000),  # README: median ~8,000 people/km^2
    max_density_km2=(50_000, 54_000),  # README: max ~52,000
    water_surplus=0.011,
    osm_buildings=8280,
    osm_parking=223,
    osm_repaired="feature 7511",
    osm_dropped="feature 0",
    li_buildings=449,
    building_coverage=0.42,  # README: buildings cover 42% of the box
)

DATA_SETS = [data for data in (FIXTURE, FULL) if (data.root / "philadelphia").is_dir()]


def pytest_report_header() -> str:
    if FULL in DATA_SETS:
        return f"data sets: fixture ({FIXTURE.root}) and full ({FULL.root})"
    return f"data sets: fixture ({FIXTURE.root}) only; no full data at {FULL.root}"


@pytest.fixture(scope="session", params=DATA_SETS, ids=lambda data: data.name)
def data(request) -> DataSet:
    return request.param


@pytest.fixture(scope="session")
def data_dir(data: DataSet) -> Path:
    return data.root


class NoSkips:
    """Fails the run when any test was skipped (or xfailed): a test that did not run is not a
    pass, on any machine. Reports the skipped tests at the end."""

    def __init__(self) -> None:
        self.skipped: list[str] = []

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        if report.skipped:
            self.skipped.append(report.nodeid)

    def pytest_terminal_summary(self, terminalreporter) -> None:
        if self.skipped:
            terminalreporter.write_line(
                f"{len(self.skipped)} skipped, and a skip fails this suite (tests/conftest.py): "
                + ", ".join(self.skipped),
                red=True,
            )

    @pytest.hookimpl(trylast=True)
    def pytest_sessionfinish(self, session: pytest.Session) -> None:
        if self.skipped and session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_configure(config: pytest.Config) -> None:
    config.pluginmanager.register(NoSkips(), "no-skips")


# A bound simulator sends HEARTBEAT at 1 Hz of simulated time; a starved one (load 14 on two
# cores) may lag by seconds, a broken one never sends or exits, which fails at once.
FIRST_HEARTBEAT_S = 60.0


@pytest.fixture
def sims(tmp_path) -> Iterator[SimPool]:
    """Start simulators with ``sims.start(...)``: each is returned once it has bound its ports."""
    pool = SimPool(tmp_path)
    yield pool
    pool.close()


# What a simulator flying for the service is started with: the causes the service assesses, so
# that the engine's reach sets are the flight's (the demo starts its simulator so too).
SERVICE_SIM_ARGS = ("--hazard-model", AssessmentConfig().hazard_model)


@pytest.fixture
def service_sims(tmp_path) -> Iterator[SimPool]:
    """:func:`sims` for tests of the service: every simulator flies the service's hazard model."""
    pool = SimPool(tmp_path, SERVICE_SIM_ARGS)
    yield pool
    pool.close()


def first_heartbeat(link: MavlinkEndpoint, sim: SimProcess) -> None:
    """Wait for the simulator's first HEARTBEAT on ``link``; fail, with its log, if it exits
    first or sends none within :data:`FIRST_HEARTBEAT_S`."""
    sim.wait_ready()
    deadline = time.monotonic() + FIRST_HEARTBEAT_S
    while time.monotonic() < deadline:
        if wait_for(link, lambda m: m.name == "HEARTBEAT", 1.0) is not None:
            return
        if not sim.alive():
            pytest.fail(f"the simulator exited before its first HEARTBEAT:\n{sim.log_text()}")
    pytest.fail(f"no HEARTBEAT within {FIRST_HEARTBEAT_S:.0f} s:\n{sim.log_text()[-3000:]}")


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
            first_heartbeat(link, sim)
            return link

        yield open_link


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
def database(kind: str, tmp_path: Path) -> Iterator[tuple[str, str | None]]:
    """An empty database: ``(url, schema)``, the PostgreSQL schema dropped afterwards."""
    if kind == "sqlite":
        yield f"sqlite:///{tmp_path / 'prreach.db'}", None
        return
    schema = f"prreach_test_{uuid.uuid4().hex[:12]}"
    try:
        yield POSTGRES_URL, schema
    finally:
        drop_schema(schema)


@contextmanager
def opener(kind: str, tmp_path: Path) -> Iterator[StoreFactory]:
    """A function that opens (or reopens) one database; every store is disposed after."""
    opened: list[Store] = []
    with database(kind, tmp_path) as (url, schema):

        def factory() -> Store:
            store = create_store(url, schema=schema)
            opened.append(store)
            return store

        try:
            yield factory
        finally:
            for store in opened:
                store.dispose()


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


@pytest.fixture(scope="session")
def db_opener() -> Callable[[str, Path], contextlib.AbstractContextManager[StoreFactory]]:
    """:func:`opener` itself, for fixtures of a wider scope than ``open_store``."""
    return opener


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def empty_database(request, tmp_path) -> Iterator[tuple[str, str | None]]:
    """``(url, schema)`` of an empty database, SQLite and PostgreSQL."""
    with database(request.param, tmp_path) as url_schema:
        yield url_schema


@pytest.fixture
def postgres_database() -> Iterator[str]:
    """The URL of a new database on the PostgreSQL server, dropped afterwards (for processes
    that take a URL, where a schema of the shared database will not do)."""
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


@pytest.fixture
def fenced_short_hop(tmp_path) -> Path:
    """The short hop's ``.plan`` with an exclusion circle of 3 m where it takes off."""
    missions = Path(__file__).resolve().parents[1] / "missions"
    plan = json.loads((missions / "center_city_east_short_hop.plan").read_text())
    home = plan["mission"]["plannedHomePosition"]
    plan["geoFence"]["circles"] = [
        {"circle": {"center": home[:2], "radius": 3.0}, "inclusion": False, "version": 1}
    ]
    path = tmp_path / "fenced.plan"
    path.write_text(json.dumps(plan))
    return path

"""Fixtures shared by every test folder: simulators on free SITL instances (see
``sim.harness``), always stopped, and ground-station links to them; the data sets the map
tests run on; and the rule that a skipped test fails the run.

Data sets: the committed fixture ``tests/data`` always, and the full shared data directory
(``$PRREACH_DATA_DIR``, else ``../shared/data`` beside the repository) in addition where it
exists. Tests take the ``data`` fixture and run once per data set present; a data set that is
absent yields no parameter, never a skip.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from prreach_gcs.link import MavlinkEndpoint, wait_for
from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.registry import DATA_ENV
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

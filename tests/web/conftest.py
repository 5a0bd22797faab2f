"""Browser fixtures: Debian's chromium driven by Playwright, the API app with the dashboard
on a real uvicorn, and a ground service on a simulator for the live tests.

Every page a test opens records its requests and console messages; at the end of the test
the page must have asked nothing of any host but the server and logged no console error, and
its screenshots are in the test's ``tmp_path``.  ``PRREACH_SCREENSHOTS=docs/screenshots``
also copies the ones the README shows there.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from PIL import Image
from playwright.sync_api import Browser, ConsoleMessage, Page, sync_playwright

from prreach_gcs.api.app import create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.api.settings import ApiSettings
from prreach_gcs.api.web import BUILD_COMMAND, WEB_DIR, dashboard_ready
from prreach_gcs.maps import load_map
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.fleet import GroundFleet
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.jobs import AssessmentQueue
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import Store, create_store
from prreach_gcs.store.access import create_token
from sim.harness import SimPool, SimProcess
from tests.conftest import SERVICE_SIM_ARGS

CHROMIUM = "/usr/bin/chromium"  # Debian's package; never a downloaded browser
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
VIEWPORT = {"width": 1280, "height": 800}
ORGANISATION = "acme"
SERVICE_SYSID = 245
ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "center_city_east_short_hop.plan"  # the demo's
MISSION_HOME = "39.9526,-75.1652,12"


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (apt-get install chromium)")
    if not dashboard_ready(WEB_DIR):
        pytest.fail(f"the dashboard's assets are not built: run `{BUILD_COMMAND}`")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@dataclass
class Dashboard:
    """The API app with the dashboard on 127.0.0.1, and a token per role."""

    store: Store
    server: ApiServer
    tokens: dict[str, str]
    port: int = 0
    fleet: GroundFleet | None = None
    queue: AssessmentQueue | None = None

    @property
    def url(self) -> str:
        return self.server.url

    def restart(self) -> None:
        """Start a new app on the port of the stopped one (the second half of a restart)."""
        self.server = serve(self.store, self.fleet, self.queue, self.port)


def serve(store: Store, fleet, queue, port: int = 0) -> ApiServer:
    app = create_app(ApiSettings(web_dir=WEB_DIR), store=store, fleet=fleet, queue=queue)
    return ApiServer(app, "127.0.0.1", port).start()


def role_tokens(store: Store) -> dict[str, str]:
    return {
        role: create_token(
            store, name=f"web-{role}", role=role,
            operator=ORGANISATION if role == "operator" else None,
        )[1]
        for role in ("operator", "regulator", "admin")
    }  # fmt: skip


@contextlib.contextmanager
def dashboard_on(store: Store, fleet=None, queue=None) -> Iterator[Dashboard]:
    tokens = role_tokens(store)
    server = serve(store, fleet, queue)
    dashboard = Dashboard(store, server, tokens, server.port, fleet, queue)
    try:
        yield dashboard
    finally:
        dashboard.server.stop()


@pytest.fixture
def dashboard(tmp_path) -> Iterator[Dashboard]:
    """The dashboard over an empty database, no vehicle link, one assessment worker."""
    store = create_store(f"sqlite:///{tmp_path / 'web.db'}")
    queue = AssessmentQueue(store, render_png=assessment_png)
    try:
        with dashboard_on(store, queue=queue) as running:
            yield running
    finally:
        queue.close()
        store.dispose()


@dataclass
class Flight:
    """A simulator linked to a ground service whose API serves the dashboard."""

    sim: SimProcess
    service: GroundService
    dashboard: Dashboard
    operator: object  # the operator's MAVLink endpoint on the sim's API link

    @property
    def vehicle(self) -> int:
        return 1 + self.sim.instance


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> Iterator[Flight]:
    """One simulator and ground service for a module's live tests (at the mission's home)."""
    from prreach_gcs.link import MavlinkEndpoint, wait_for

    tmp = tmp_path_factory.mktemp("flight")
    pool = SimPool(tmp, SERVICE_SIM_ARGS)
    store = create_store(f"sqlite:///{tmp / 'service.db'}")
    config = ServiceConfig(
        assessment=AssessmentConfig(threshold=1e-3, period_steps=20, horizon=10),
        hazards=HazardConfig(wind_threshold_m_s=6.0),
        mission_poll_s=2.0,
    )
    try:
        sim = pool.start(speed=1.0, extra_args=("--home", MISSION_HOME))
        service = GroundService(
            [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"], store=store,
            hazard_map=load_map("default"), config=config,
            options=ServiceOptions(sysid=SERVICE_SYSID, operator=ORGANISATION),
            render_png=assessment_png,
        ).start()  # fmt: skip
        operator = MavlinkEndpoint(
            sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250,
            compid=190,
        )  # fmt: skip
        assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 15.0), sim.log_text()
        with dashboard_on(store, fleet=GroundFleet(service)) as running:
            yield Flight(sim, service, running, operator)
        operator.close()
        service.stop()
    finally:
        pool.close()
        store.dispose()


@dataclass
class Tab:
    """A browser page on the dashboard, with what it asked for and what it logged."""

    page: Page
    base_url: str
    shots: Path
    requests: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    # Chromium logs every refused request (a 4xx, a closed port) as a console error; a test
    # that provokes one on purpose names it here (a part of "<message> <path>"), and only
    # those are let through.
    expected_refusals: set[str] = field(default_factory=set)

    def login(self, token: str, hash_: str = "#/fleet") -> Page:
        self.page.goto(f"{self.base_url}/{hash_}")
        self.page.fill('input[name="token"]', token)
        self.page.click('button[type="submit"]')
        return self.page

    def screenshot(self, name: str, *, docs: bool = False) -> Path:
        """Save the page as ``name.png``; a ``docs`` one also goes to $PRREACH_SCREENSHOTS."""
        path = self.shots / f"{name}.png"
        self.page.screenshot(path=path, full_page=True)
        keep = os.environ.get("PRREACH_SCREENSHOTS")
        if keep and docs:  # 256 colours: a third of the size, the same to the eye
            Path(keep).mkdir(parents=True, exist_ok=True)
            with Image.open(path) as image:
                image.quantize(256).save(Path(keep) / path.name, optimize=True)
        return path

    def foreign_requests(self) -> list[str]:
        server = urlsplit(self.base_url).netloc
        return [
            url
            for url in self.requests
            if urlsplit(url).scheme not in ("blob", "data") and urlsplit(url).netloc != server
        ]


@pytest.fixture
def open_tab(browser, tmp_path) -> Iterator[Callable[..., Tab]]:
    """Open dashboard tabs; each must stay on the server and log no console error."""
    tabs: list[Tab] = []

    def open_(base_url: str, viewport: dict[str, int] = VIEWPORT) -> Tab:
        context = browser.new_context(viewport=viewport)
        tab = Tab(context.new_page(), base_url, tmp_path)
        tab.page.on("request", lambda request: tab.requests.append(request.url))
        tab.page.on("console", lambda message: _console(tab, message))
        tab.page.on("pageerror", lambda error: tab.console_errors.append(f"uncaught {error.stack}"))
        tabs.append(tab)
        return tab

    yield open_
    for index, tab in enumerate(tabs):
        with contextlib.suppress(Exception):
            tab.page.screenshot(path=tmp_path / f"final-{index}.png")
        tab.page.context.close()
    problems = [(t.foreign_requests(), t.console_errors) for t in tabs]
    assert all(not foreign for foreign, _ in problems), f"requests off the server: {problems}"
    assert all(not errors for _, errors in problems), f"console errors: {problems}"


def _console(tab: Tab, message: ConsoleMessage) -> None:
    if message.type != "error":
        return
    seen = f"{message.text} {urlsplit(message.location.get('url', '')).path}"
    if any(refusal in seen for refusal in tab.expected_refusals):
        return
    tab.console_errors.append(f"{message.text} at {message.location}")

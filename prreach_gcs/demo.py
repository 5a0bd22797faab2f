"""The demo: the simulator and the service, one mission flown with a hazard mid-flight.

Starts the simulator on a free SITL instance (home at the mission's home) and the service in
this process, then runs the operator's flight script (:mod:`sim.demo`): upload over the API
link, arm through the service's arm authorisation, start, inject the hazard part-way, wait for
the response, let the flight finish.  Prints the assessment, the event timeline with latencies
and the risk-to-go before and after the new gains; the records stay in the store.  The REST
API and the dashboard are served meanwhile, with a read-only token printed for them; ``keep``
leaves both up after the flight until Ctrl-C.  Every process it starts is stopped on exit.

This is the one module of the product that composes the simulator with the service: it sits
above the API (which it serves) and below the commands (``prreach-gcs demo`` parses its
arguments and calls :func:`run_demo`); :mod:`sim` never imports the service.
"""

from __future__ import annotations

import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

from prreach_gcs.api.server import DEFAULT_HTTP, ApiServer, service_api
from prreach_gcs.api.web import BUILD_COMMAND, WEB_DIR, dashboard_ready
from prreach_gcs.domain import Outcome
from prreach_gcs.link import LinkError, MavlinkEndpoint
from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import MissionError, load_mission
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.report.events import timeline
from prreach_gcs.report.summary import assessment_lines
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.server import SWITCH_INTERVAL_S, GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
from prreach_gcs.store import EventKind, Store, create_store
from prreach_gcs.store.access import Role, create_token
from sim.demo import DemoFlight, fly
from sim.harness import poll_until, running_sim

__all__ = ["DemoOptions", "run_demo"]

SERVICE_SYSID, OPERATOR_SYSID = 245, 250


@dataclass(frozen=True)
class DemoOptions:
    """What ``prreach-gcs demo`` was asked for (see its ``--help``)."""

    mission: Path
    hazard: str
    db: str
    outcome: Outcome
    speed: float
    inject_at: float
    threshold: float | None = None
    http: str | None = None
    keep: bool = False


def run_demo(options: DemoOptions) -> int:
    """Fly the demo; 0 when flown, 1 when the service denied arming, 2 on an error."""
    try:
        mission = load_mission(options.mission)
        hazard_map = load_map("default")
    except (MissionError, OSError, ValueError) as error:
        print(f"prreach-gcs demo: error: {error}", file=sys.stderr)
        return 2
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # see prreach_gcs.service.server
    home = mission.home
    store = create_store(options.db)
    first_event = max((event.id for event in store.events()), default=0)
    assessment = AssessmentConfig(primary_outcome=options.outcome)
    if options.threshold is not None:
        assessment = replace(assessment, threshold=options.threshold)
    config = ServiceConfig(assessment=assessment)
    # The sim flies the causes the service assesses, so the reach sets are the flight's.
    sim_args = ("--home", f"{home.latitude_deg},{home.longitude_deg},{home.altitude_m}",
                "--hazard-model", assessment.hazard_model)  # fmt: skip
    flight = DemoFlight(
        name=options.mission.name,
        items=link_items_from_mission(mission),
        cruise_speed_m_s=mission.cruise_speed_m_s,
        hazard=options.hazard,
        inject_seq=max(1, round(options.inject_at * len(mission.items))),
        service_sysid=SERVICE_SYSID,
    )

    with (
        tempfile.TemporaryDirectory(prefix="prreach-demo-") as log_dir,
        running_sim(
            Path(log_dir),
            speed=options.speed,
            extra_args=sim_args,
        ) as sim,
    ):
        vehicle = 1 + sim.instance
        service = GroundService(
            [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"],
            store=store, hazard_map=hazard_map, config=config,
            options=ServiceOptions(sysid=SERVICE_SYSID),
            render_png=assessment_png,
        ).start()  # fmt: skip
        operator = MavlinkEndpoint(
            sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]),
            sysid=OPERATOR_SYSID, compid=190,
        )  # fmt: skip

        def session() -> VehicleSession:
            return poll_until(lambda: service.session(vehicle), 15.0, "the service to see it")

        def assessed() -> str:
            if not session().assessed.wait(120.0):
                raise TimeoutError("no assessment within 120 s")
            result = session().assessment
            if result is None:  # withdrawn since: the vehicle's mission changed
                raise MissionError("the assessment was withdrawn: the vehicle's mission changed")
            return "\n".join(
                [f"assessment: {result.verdict.value}, risk {result.risk:.3g}",
                 *assessment_lines(result, mission, hazard_map)]
            )  # fmt: skip

        http = None
        try:
            http = _serve_dashboard(options.http, store, service)
            code = fly(operator, vehicle, flight, assessed=assessed,
                       responded=lambda: _responded(session()))  # fmt: skip
            if options.keep:
                _wait_for_ctrl_c(http)
        except (LinkError, MissionError, TimeoutError, OSError) as error:
            print(f"prreach-gcs demo: error: {error}\n--- simulator log ---\n"
                  f"{sim.log_text()[-2000:]}", file=sys.stderr)  # fmt: skip
            code = 2
        finally:
            if http is not None:
                http.stop()
            operator.close()
            service.stop()
    lines = timeline(store.events(after_id=first_event))
    if lines:
        print("\n".join(lines))
    store.dispose()
    print(f"records kept in {options.db}")
    return code


def _responded(session: VehicleSession) -> bool:
    """Whether the service has answered the hazard (a gain set, or a response that ended)."""
    done = (EventKind.VERIFIED, EventKind.REFUSED, EventKind.FAILED)
    events = session.store.events(vehicle_id=session.vehicle_id, kinds=done)
    return any("gain_id" in e.details or e.details.get("stage") == "response" for e in events)


def _serve_dashboard(address: str | None, store: Store, service: GroundService) -> ApiServer:
    """The API and the dashboard over the demo's records, and a read-only token for them."""
    http = service_api(address or DEFAULT_HTTP, store, service).start()
    stamp = time.strftime("%Y%m%d-%H%M%S")
    _, token = create_token(store, name=f"demo-viewer-{stamp}", role=Role.REGULATOR,
                            expires_days=1.0)  # fmt: skip
    if dashboard_ready(WEB_DIR):
        print(f"dashboard: {http.url}/  (read-only token, valid for a day: {token})", flush=True)
    else:
        print(f"no dashboard (run `{BUILD_COMMAND}` first); REST API on {http.url}/api/v1 "
              f"(read-only token, valid for a day: {token})", flush=True)  # fmt: skip
    return http


def _wait_for_ctrl_c(http: ApiServer) -> None:
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    print(f"the flight is over; the dashboard stays up at {http.url}/ until Ctrl-C", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        signal.signal(signal.SIGINT, previous)

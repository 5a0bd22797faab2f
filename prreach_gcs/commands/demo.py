"""``prreach-gcs demo``: the simulator and the service, one mission flown with a hazard mid-flight.

Starts the simulator on a free SITL instance (home at the mission's home) and the service in
this process, then runs the operator's flight script (:mod:`sim.demo`): upload over the API
link, arm through the service's arm authorisation, start, inject the hazard part-way, wait for
the response, let the flight finish.  Prints the assessment, the event timeline with latencies
and the risk-to-go before and after the new gains; the records stay in ``--db``.  The REST
API and the dashboard are served meanwhile (``--http``), with a read-only token printed for
them; ``--keep`` leaves both up after the flight until Ctrl-C.  Every process it starts is
stopped on exit.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from prreach_gcs.api.server import DEFAULT_HTTP
from prreach_gcs.domain import OUTCOMES, Outcome

if TYPE_CHECKING:
    from prreach_gcs.api.server import ApiServer
    from prreach_gcs.service.server import GroundService
    from prreach_gcs.store import Store

# The sample missions ship with the source tree, beside the package.
MISSION = Path(__file__).resolve().parents[2] / "missions" / "center_city_east_short_hop.plan"
SERVICE_SYSID, OPERATOR_SYSID = 245, 250
HAZARDS = ("wind", "motor", "gps")  # what sim.demo can inject


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Start the simulator and the service, fly a mission over Philadelphia, inject a "
        "hazard part-way and print the assessment, the event timeline with latencies and "
        "the risk-to-go before and after the new gains. Records stay in --db."
    )
    parser.add_argument("--mission", help=f"mission file (default: {MISSION})")
    parser.add_argument("--hazard", choices=HAZARDS, default="wind")
    parser.add_argument(
        "--db", default="sqlite:///prreach-demo.db", help="SQLAlchemy URL or SQLite file path"
    )
    parser.add_argument(
        "--threshold", type=float, help="risk per flight above which arming is denied"
    )
    parser.add_argument(
        "--outcome",
        choices=[o.value for o in OUTCOMES],
        default=Outcome.BUILDING.value,
        help="outcome whose gain sets are flown (building: the larger risk in Center City)",
    )
    parser.add_argument("--speed", type=float, default=2.0, help="simulator speed factor")
    parser.add_argument(
        "--inject-at",
        type=float,
        default=0.4,
        metavar="FRACTION",
        help="inject when this fraction of the mission's items is done",
    )
    parser.add_argument(
        "--http",
        default=DEFAULT_HTTP,
        metavar="HOST:PORT",
        help=f"serve the REST API and the dashboard there (default {DEFAULT_HTTP}; port 0: any)",
    )
    parser.add_argument(
        "--keep",
        action="store_true",
        help="after the flight, keep the simulator, the service and the dashboard up until Ctrl-C",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prreach_gcs.link import LinkError, MavlinkEndpoint
    from prreach_gcs.maps.registry import load_map
    from prreach_gcs.mission import MissionError, load_mission
    from prreach_gcs.report.assessment import assessment_png
    from prreach_gcs.report.events import timeline
    from prreach_gcs.report.summary import assessment_lines
    from prreach_gcs.service.assessment import AssessmentConfig
    from prreach_gcs.service.convert import link_items_from_mission
    from prreach_gcs.service.server import SWITCH_INTERVAL_S, GroundService
    from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
    from prreach_gcs.store import EventKind, create_store
    from sim.demo import DemoFlight, fly
    from sim.harness import poll_until, running_sim

    mission_path = Path(args.mission) if args.mission else MISSION
    try:
        mission = load_mission(mission_path)
        hazard_map = load_map("default")
    except (MissionError, OSError, ValueError) as error:
        print(f"prreach-gcs demo: error: {error}", file=sys.stderr)
        return 2
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # see prreach_gcs.service.server
    home = mission.home
    store = create_store(args.db)
    first_event = max((event.id for event in store.events()), default=0)
    config = ServiceConfig(
        assessment=AssessmentConfig(
            primary_outcome=Outcome(args.outcome),
            **({} if args.threshold is None else {"threshold": args.threshold}),
        )
    )
    flight = DemoFlight(
        name=mission_path.name,
        items=link_items_from_mission(mission),
        cruise_speed_m_s=mission.cruise_speed_m_s,
        hazard=args.hazard,
        inject_seq=max(1, round(args.inject_at * len(mission.items))),
        service_sysid=SERVICE_SYSID,
    )

    def responded(session: VehicleSession) -> bool:
        done = (EventKind.VERIFIED, EventKind.REFUSED, EventKind.FAILED)
        events = session.store.events(vehicle_id=session.vehicle_id, kinds=done)
        return any("gain_id" in e.details or e.details.get("stage") == "response" for e in events)

    with (
        tempfile.TemporaryDirectory(prefix="prreach-demo-") as log_dir,
        running_sim(
            Path(log_dir),
            speed=args.speed,
            extra_args=("--home", f"{home.latitude_deg},{home.longitude_deg},{home.altitude_m}"),
        ) as sim,
    ):
        vehicle = 1 + sim.instance
        service = GroundService(
            [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"],
            store=store, hazard_map=hazard_map, config=config, sysid=SERVICE_SYSID,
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
            return "\n".join(
                [f"assessment: {result.verdict.value}, risk {result.risk:.3g}",
                 *assessment_lines(result, mission, hazard_map)]
            )  # fmt: skip

        http = None
        try:
            http = _serve_dashboard(args.http, store, service)
            code = fly(operator, vehicle, flight, assessed=assessed,
                       responded=lambda: responded(session()))  # fmt: skip
            if args.keep:
                _wait_for_ctrl_c(http)
        except (LinkError, TimeoutError, OSError) as error:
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
    print(f"records kept in {args.db}")
    return code


def _serve_dashboard(address: str, store: Store, service: GroundService) -> ApiServer:
    """The API and the dashboard over the demo's records, and a read-only token for them."""
    from prreach_gcs.api.server import service_api
    from prreach_gcs.api.web import BUILD_COMMAND, WEB_DIR, dashboard_ready
    from prreach_gcs.store.access import Role, create_token

    http = service_api(address, store, service).start()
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

"""``prreach-gcs demo``: the simulator and the service, one mission flown with a hazard mid-flight.

Starts the simulator on a free SITL instance (home at the mission's home) and the service in
this process, uploads the sample mission as an operator would (over the API link), arms
through the service's arm authorisation, starts the mission, injects the hazard when the
vehicle is part-way, waits for the response, lets the flight finish and prints the
assessment, the event timeline with latencies and the risk-to-go before and after the new
gains.  The records stay in ``--db``.  Every process it starts is stopped on exit.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from prreach_gcs.commands.serve import format_event
from prreach_gcs.link import CommandClient, LinkError, MavlinkEndpoint, MissionClient, ParamClient
from prreach_gcs.link.commands import wait_for
from prreach_gcs.maps.registry import NamedMap, load_map, project_root
from prreach_gcs.mission import Mission, MissionError, load_mission
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.server import SWITCH_INTERVAL_S, GroundService
from prreach_gcs.service.suggestion import suggest_mission
from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
from prreach_gcs.store import Event, EventKind, Store, create_store
from sim.harness import poll_until, running_sim

DEFAULT_MISSION = project_root() / "missions" / "center_city_east_short_hop.plan"
SERVICE_SYSID, OPERATOR_SYSID = 245, 250
ARM, DO_SET_MODE, INJECT_FAILURE = 400, 176, 420
PX4_AUTO, PX4_AUTO_MISSION = 4, 4
FAILURE_UNIT = {"motor": 101, "gps": 4}
FAILURE_TYPE_OK, FAILURE_TYPE_WRONG = 0, 4
NAV_LAND = 21
FLIGHT_TIMEOUT_S, LAND_TIMEOUT_S = 240.0, 90.0  # simulated flight at --speed, in wall seconds
DEMO_WIND_E_M_S = 10.0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="fly a sample mission in the simulator with a hazard injected mid-flight",
        description=(
            "Start the simulator and the service, fly a mission over Philadelphia, inject a "
            "hazard part-way and print the assessment, the event timeline with latencies and "
            "the risk-to-go before and after the new gains. Records stay in --db."
        ),
    )
    parser.add_argument("--mission", default=str(DEFAULT_MISSION), help="mission file")
    parser.add_argument("--hazard", choices=["wind", "motor", "gps"], default="wind")
    parser.add_argument(
        "--db", default="sqlite:///prreach-demo.db", help="SQLAlchemy URL or SQLite file path"
    )
    parser.add_argument("--threshold", type=float, default=AssessmentConfig().threshold)
    parser.add_argument(
        "--outcome",
        choices=["person", "building"],
        default="building",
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
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        mission = load_mission(args.mission)
        hazard_map = load_map("default")
    except (MissionError, OSError, ValueError) as error:
        print(f"prreach-gcs demo: error: {error}", file=sys.stderr)
        return 2
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # see prreach_gcs.service.server
    home = mission.home
    store = create_store(args.db)
    first_event = max((event.id for event in store.events()), default=0)
    config = ServiceConfig(
        assessment=AssessmentConfig(threshold=args.threshold, primary_outcome=args.outcome)
    )
    with (
        tempfile.TemporaryDirectory(prefix="prreach-demo-") as log_dir,
        running_sim(
            Path(log_dir),
            speed=args.speed,
            extra_args=("--home", f"{home.latitude_deg},{home.longitude_deg},{home.altitude_m}"),
        ) as sim,
    ):
        service = GroundService(
            [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"],
            store=store, hazard_map=hazard_map, config=config, sysid=SERVICE_SYSID,
        ).start()  # fmt: skip
        operator = MavlinkEndpoint(
            sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]),
            sysid=OPERATOR_SYSID, compid=190,
        )  # fmt: skip
        try:
            code = _fly(args, mission, sim, service, operator)
        except (LinkError, TimeoutError) as error:
            print(f"prreach-gcs demo: error: {error}\n--- simulator log ---\n"
                  f"{sim.log_text()[-2000:]}", file=sys.stderr)  # fmt: skip
            code = 2
        finally:
            operator.close()
            service.stop()
    _print_summary(store, first_event)
    store.dispose()
    print(f"records kept in {args.db}")
    return code


def _fly(args, mission, sim, service: GroundService, operator: MavlinkEndpoint) -> int:
    vehicle = 1 + sim.instance
    if wait_for(operator, lambda m: m.name == "HEARTBEAT", 15.0) is None:
        raise TimeoutError("the simulator sent no HEARTBEAT")
    params = ParamClient(operator, vehicle)
    for name, value, kind in (("COM_ARM_AUTH_ID", SERVICE_SYSID, 6), ("COM_ARM_AUTH_REQ", 1, 6),
                              ("COM_ARM_AUTH_TO", 5.0, 9), ("SYS_FAILURE_EN", 1, 6),
                              ("MPC_XY_CRUISE", mission.cruise_speed_m_s, 9)):  # fmt: skip
        params.set(name, value, kind)
    print(f"uploading {Path(args.mission).name} ({len(mission.items)} items)")
    MissionClient(operator, vehicle).upload(link_items_from_mission(mission))
    session = poll_until(lambda: service.session(vehicle), 15.0, "the service to see the vehicle")
    if not session.assessed.wait(120.0):
        raise TimeoutError("no assessment within 120 s")
    print(f"assessment: {session.assessment.verdict.value}, risk {session.assessment.risk:.3g}")
    _print_where(session.assessment)
    _print_suggestion(mission, session.assessment, service.map)
    ack = CommandClient(operator, vehicle, timeout_s=6.0, retries=1).long(ARM, 1.0)
    if not ack.accepted:
        print(f"arming denied by the service (MAV_RESULT {ack.result}); the mission is not flown")
        return 1
    commands = CommandClient(operator, vehicle, timeout_s=1.0)
    commands.long(DO_SET_MODE, 1.0, PX4_AUTO, PX4_AUTO_MISSION)
    inject_seq = max(1, round(args.inject_at * len(mission.items)))
    poll_until(lambda: _mission_seq(operator) >= inject_seq, 300.0, f"mission item {inject_seq}")
    print(f"injecting {args.hazard} at mission item {inject_seq}")
    _inject(args.hazard, params, commands, on=True)
    poll_until(lambda: _responded(session), 60.0, "the service's response")
    # The fault has been answered; clearing it lets the demo's flight end on its own.
    time.sleep(5.0)
    _inject(args.hazard, params, commands, on=False)
    _finish(operator, commands)
    return 0


def _print_where(assessment: MissionAssessment) -> None:
    """Each cause's risk and the hot spot that carries most of it."""
    document = assessment.to_dict()
    causes = document["causes"][assessment.scored_gains]
    print("  risk per cause: " + ", ".join(
        f"{cause} {1 - entry['success_probability']:.3g}" for cause, entry in causes.items()
    ))  # fmt: skip
    areas = document["contributors"]["areas"]
    if areas:
        print(f"  top hot spot: {areas[0]['label']}, {areas[0]['share']:.1%} of the risk")


def _print_suggestion(mission: Mission, assessment: MissionAssessment, named: NamedMap) -> None:
    """What the pre-flight route search would change (the demo still flies the original)."""
    if named.frame is None:
        return
    suggestion = suggest_mission(mission, named.maps, named.frame, assessment.config)
    print(f"  lower-risk route (assess --suggest): {suggestion.note()}")


def _inject(hazard: str, params: ParamClient, commands: CommandClient, *, on: bool) -> None:
    if hazard == "wind":
        params.set("SIH_WIND_E", DEMO_WIND_E_M_S if on else 0.0, 9)
        return
    kind = FAILURE_TYPE_WRONG if on else FAILURE_TYPE_OK
    ack = commands.long(INJECT_FAILURE, FAILURE_UNIT[hazard], kind, 1)
    if not ack.accepted:
        raise LinkError(f"MAV_CMD_INJECT_FAILURE refused (result {ack.result})")


def _finish(operator: MavlinkEndpoint, commands: CommandClient) -> None:
    """Wait for the mission to land; command a landing if it takes too long."""
    try:
        poll_until(lambda: _landed(operator), FLIGHT_TIMEOUT_S, "the end of the flight")
        return
    except TimeoutError:
        print(f"the mission did not end within {FLIGHT_TIMEOUT_S:.0f} s; commanding LAND")
    commands.long(NAV_LAND, 0.0, 0.0, 0.0, float("nan"), float("nan"), float("nan"), float("nan"))
    try:
        poll_until(lambda: _landed(operator), LAND_TIMEOUT_S, "the landing")
    except TimeoutError:
        print("still airborne; stopping the simulator")


def _mission_seq(link: MavlinkEndpoint) -> int:
    current = wait_for(link, lambda m: m.name == "MISSION_CURRENT", 2.0)
    return -1 if current is None else int(current["seq"])


def _landed(link: MavlinkEndpoint) -> bool:
    heartbeat = wait_for(link, lambda m: m.name == "HEARTBEAT" and m.compid == 1, 2.0)
    return heartbeat is not None and not heartbeat["base_mode"] & 128


def _responded(session: VehicleSession) -> bool:
    done = (EventKind.VERIFIED, EventKind.REFUSED, EventKind.FAILED)
    events = session.store.events(vehicle_id=session.vehicle_id, kinds=done)
    return any("gain_id" in e.details or e.details.get("stage") == "response" for e in events)


def _print_summary(store: Store, after_id: int) -> None:
    events = store.events(after_id=after_id)
    if not events:
        return
    print("\nevent timeline (t from the first event; latency from hazard detection):")
    start_s = events[0].monotonic_s
    for event in events:
        print(f"  t = {event.monotonic_s - start_s:7.3f} s  {format_event(event)}")
    _print_response(events)


def _print_response(events: list[Event]) -> None:
    detected = next((e for e in events if e.kind is EventKind.HAZARD_DETECTED), None)
    if detected is None:
        print("no hazard detected")
        return
    print(f"\nhazard: {detected.details.get('cause')} ({detected.details.get('signal')})")
    for event in events:
        if event.id <= detected.id:
            continue
        latency_ms = (event.monotonic_s - detected.monotonic_s) * 1e3
        if event.kind is EventKind.SOLVE_FINISHED:
            details = event.details
            print(
                f"  solve finished  +{latency_ms:6.0f} ms (solve {details['solve_time_s']:.3f}"
                f" s, verified {details['verified']}); risk over the solved window "
                f"{details['risk_before']:.4g} -> {details['risk_after']:.4g}"
            )
        elif event.kind is EventKind.RISK_TO_GO:
            before, after = event.details["before"], event.details["after"]
            change = f" ({(after - before) / before:+.2%})" if before > 0 else ""
            print(f"  risk-to-go for the rest of the flight: {before:.4g} with the gains flown "
                  f"before -> {after:.4g} with the new ones{change}")  # fmt: skip
        elif event.kind is EventKind.CONTINGENCIES:
            print("  contingencies (lowest risk-to-go first): " + ", ".join(
                f"{o['action']} {o['risk_to_go']:.3g} ({o['duration_s']:.0f} s)"
                for o in event.details["ranking"]
            ))  # fmt: skip
        elif event.kind in (EventKind.VERIFIED, EventKind.REFUSED, EventKind.FAILED):
            shown = json.dumps({k: event.details.get(k) for k in ("origin", "gain_id", "message")})
            print(f"  {event.kind.value:<15} +{latency_ms:6.0f} ms {shown}")

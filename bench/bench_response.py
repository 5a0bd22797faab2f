"""Hazard response benchmark: from onset in the simulator to a verified gain set on the vehicle.

Runs the simulator (one free SITL instance) and the ground service in this process over
loopback MAVLink, assesses the Independence Mall hop, then per cause repeats: inject the hazard
(wind through ``SIH_WIND_E``, motor and GPS through MAV_CMD_INJECT_FAILURE), wait for the
``verified`` event, clear the hazard and wait until the detector has cleared it.  Onset is the
moment the injection is sent; both clocks are this process's ``time.monotonic``.

The service's work runs in its worker processes, and for comparison in threads of the service
process (what it did before, GIL-bound), one service after the other on the same simulator in
the same run; ``--hogs N`` adds N CPU-bound background processes for the whole run (ended
with it).  Prints a table and writes ``bench/results/response.json``.  Run from the project
root:

    python bench/bench_response.py [--trials 30] [--hogs 2] [--work-in processes threads]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

from timing import save_report, stats  # bench/timing.py: scripts run from bench/ on sys.path

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.link import CommandClient, MavlinkEndpoint, MissionClient, ParamClient, wait_for
from prreach_gcs.link.ids import Command, FailureType, FailureUnit
from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.server import SWITCH_INTERVAL_S, GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
from prreach_gcs.store import EventKind, create_store
from sim.harness import SimProcess, running_sim

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "independence-mall-hop.waypoints"
HOME = "39.9505025,-75.1495915,12"
UNITS = {Cause.ROTOR: FailureUnit.SYSTEM_MOTOR, Cause.SENSOR: FailureUnit.SENSOR_GPS}
SERVICE_SYSID = 245


def set_hazard(cause: Cause, on: bool, params: ParamClient, commands: CommandClient) -> None:
    if cause is Cause.WIND:
        params.set("SIH_WIND_E", 10.0 if on else 0.0, 9)
        return
    kind = FailureType.WRONG if on else FailureType.OK
    ack = commands.long(Command.INJECT_FAILURE, UNITS[cause], kind, 1)
    if not ack.accepted:
        raise RuntimeError(f"INJECT_FAILURE {cause} refused ({ack.result})")


class Trial(NamedTuple):
    onset_to_verified_s: float
    detection_to_verified_s: float  # the service's own part: the rest is the detector's wait
    origin: str  # of the verified set: offline or online


def trial(cause: Cause, session: VehicleSession, params, commands) -> Trial:
    """One hazard, from its injection to the verified set on the vehicle."""
    last = max((e.id for e in session.store.events()), default=0)
    onset_s = time.monotonic()
    set_hazard(cause, True, params, commands)
    deadline = onset_s + 20.0
    while time.monotonic() < deadline:
        for event in session.store.events(after_id=last, kinds=[EventKind.VERIFIED]):
            if event.details.get("cause") == cause.value:
                (detected, *_) = session.store.events(
                    after_id=last, kinds=[EventKind.HAZARD_DETECTED]
                )
                set_hazard(cause, False, params, commands)
                _wait_cleared(session, cause)
                return Trial(event.monotonic_s - onset_s, event.monotonic_s - detected.monotonic_s,
                             str(event.details.get("origin")))  # fmt: skip
        time.sleep(0.005)
    set_hazard(cause, False, params, commands)
    raise TimeoutError(f"{cause}: no verified gain set 20 s after onset")


def _wait_cleared(session: VehicleSession, cause: Cause) -> None:
    deadline = time.monotonic() + 20.0
    while cause in session.detector.active and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)  # let the response thread finish any late online upload


@contextlib.contextmanager
def cpu_hogs(count: int, seconds: float) -> Iterator[None]:
    """``count`` processes spinning a core each, ``seconds`` at most, killed on the way out."""
    spin = f"import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end: pass"
    hogs = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(count)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def add_load_options(parser: argparse.ArgumentParser) -> None:
    """``--hogs N`` (see :func:`cpu_hogs`) and ``--work-in`` (where the service does its work),
    shared by the response benchmarks."""
    parser.add_argument("--hogs", type=int, default=0, help="CPU-bound background processes")
    parser.add_argument("--work-in", nargs="+", choices=("processes", "threads"),
                        default=["threads", "processes"])  # fmt: skip


def measure(sim: SimProcess, work_in: str, trials: int, logs: Path) -> dict[str, dict]:
    """A fresh service (its work in ``work_in``) on ``sim``: ``trials`` responses per cause."""
    config = ServiceConfig(assessment=AssessmentConfig(period_steps=20, horizon=10))
    store = create_store(f"sqlite:///{logs}/{work_in}.db")
    vehicle = 1 + sim.instance
    service = GroundService(
        [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"], store=store,
        hazard_map=load_map("default"), config=config,
        options=ServiceOptions(sysid=SERVICE_SYSID), work_in=work_in,
    ).start()  # fmt: skip
    operator = MavlinkEndpoint(
        sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
    )
    results: dict[str, dict] = {}
    try:
        assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 15.0)
        params, commands = ParamClient(operator, vehicle), CommandClient(operator, vehicle)
        params.set("SYS_FAILURE_EN", 1, 6)
        MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(MISSION)))
        while (session := service.session(vehicle)) is None:
            time.sleep(0.1)
        assert session.assessed.wait(120.0), "no assessment"
        for cause in (Cause.WIND, Cause.ROTOR, Cause.SENSOR):
            runs = [trial(cause, session, params, commands) for _ in range(trials)]
            latencies = [run.onset_to_verified_s for run in runs]
            results[cause.value] = {
                **stats(latencies),
                "online_share": sum(run.origin == "online" for run in runs) / len(runs),
            }
    finally:
        operator.close()
        service.stop()
        store.dispose()
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    add_load_options(parser)
    args = parser.parse_args()
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # as ``prreach-gcs serve`` does
    load_before = os.getloadavg()
    with (
        tempfile.TemporaryDirectory() as logs,
        running_sim(Path(logs), extra_args=("--home", HOME)) as sim,
        cpu_hogs(args.hogs, seconds=3600.0),
    ):
        results = {mode: measure(sim, mode, args.trials, Path(logs)) for mode in args.work_in}
    report = {
        "benchmark": "hazard onset in the simulator -> verified gain set active on the vehicle",
        "transport": "loopback UDP MAVLink, simulator speed 1",
        "targets_ms": {"median": 250, "p95": 600},
        "background_cpu_processes": args.hogs,
        "load_average_before_after": [load_before[0], os.getloadavg()[0]],
        "machine": platform.platform(),
        "results": results,
    }
    print(f"{'work in':>10} {'cause':>8} {'n':>4} {'median ms':>10} {'p95 ms':>8} {'max ms':>8} "
          f"{'online':>7}")  # fmt: skip
    for mode, rows in results.items():
        for cause, row in rows.items():
            print(
                f"{mode:>10} {cause:>8} {row['n']:>4} {row['median_ms']:10.0f} "
                f"{row['p95_ms']:8.0f} {row['max_ms']:8.0f} {row['online_share']:7.0%}"
            )
    print(f"{args.hogs} CPU-bound background processes; load average {load_before[0]:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after")  # fmt: skip
    save_report("response", report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

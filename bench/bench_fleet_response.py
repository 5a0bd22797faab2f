"""Fleet hazard response: 3 vehicles, hazards at once, onset to a verified set on each vehicle.

Runs three simulators (free SITL instances) and one ground service in this process over
loopback MAVLink, assesses the Independence Mall hop on each, then per round injects wind
(``SIH_WIND_E``) on one vehicle alone (the baseline) or on all three within a millisecond,
and times onset -> the vehicle's first ``verified`` event; the hazards are cleared before the
next round.  The service's work runs in its worker processes, and for comparison in threads
of the service process (what it did before), one service after the other on the same
simulators in the same run; ``--hogs N`` adds N CPU-bound background processes.  Prints a table
and writes ``bench/results/fleet_response.json``.  Run from the project root (target: p95 <=
500 ms with three at once, issue 12):

    python bench/bench_fleet_response.py [--rounds 15] [--hogs 0] [--work-in processes threads]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from bench_response import (
    HOME,
    MISSION,
    SERVICE_SYSID,
    _wait_cleared,
    add_load_options,
    cpu_hogs,
)
from timing import save_report, stats  # bench/timing.py: scripts run from bench/ on sys.path

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.link import MavlinkEndpoint, MissionClient, ParamClient, wait_for
from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.server import SWITCH_INTERVAL_S, GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
from prreach_gcs.store import EventKind, create_store
from sim.harness import running_sim

ROOT = Path(__file__).resolve().parents[1]
VEHICLES = 3


def round_latencies(
    sessions: list[VehicleSession], params: list[ParamClient]
) -> list[tuple[float, float, float]]:
    """Wind on every given vehicle at once; per vehicle onset -> first verified set, and of
    that onset -> detection and the upload itself (s)."""
    last = max((e.id for e in sessions[0].store.events()), default=0)
    start = threading.Barrier(len(params))
    onsets = [0.0] * len(params)

    def inject(index: int) -> None:
        start.wait()
        onsets[index] = time.monotonic()
        params[index].set("SIH_WIND_E", 10.0, 9)

    threads = [threading.Thread(target=inject, args=(i,)) for i in range(len(params))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    latencies: list[tuple[float, float, float] | None] = [None] * len(params)
    deadline = time.monotonic() + 20.0
    while None in latencies and time.monotonic() < deadline:
        for i, session in enumerate(sessions[: len(params)]):
            if latencies[i] is None:
                verified = session.store.events(
                    after_id=last, vehicle_id=session.vehicle_id, kinds=[EventKind.VERIFIED]
                )
                if verified:
                    (detected, *_) = session.store.events(
                        after_id=last, vehicle_id=session.vehicle_id,
                        kinds=[EventKind.HAZARD_DETECTED],
                    )  # fmt: skip
                    latencies[i] = (
                        verified[0].monotonic_s - onsets[i],
                        detected.monotonic_s - onsets[i],
                        float(verified[0].details["upload_s"]),
                    )
        time.sleep(0.005)
    for i, session in enumerate(sessions[: len(params)]):
        params[i].set("SIH_WIND_E", 0.0, 9)
        _wait_cleared(session, Cause.WIND)
    if None in latencies:
        missing = sessions[latencies.index(None)]
        trail = [(e.kind.value, e.details) for e in missing.store.events(
            after_id=last, vehicle_id=missing.vehicle_id)]  # fmt: skip
        raise TimeoutError(f"no verified set 20 s after onset on vehicles {latencies}: {trail}")
    return [x for x in latencies if x is not None]


def measure(sims: list, operators: list, work_in: str, rounds: int, logs: Path) -> dict:
    """A fresh service (its work in ``work_in``) on ``sims``: one vehicle alone, then all."""
    config = ServiceConfig(assessment=AssessmentConfig(period_steps=20, horizon=10))
    store = create_store(f"sqlite:///{logs}/{work_in}.db")
    service = GroundService(
        [f"udpin:127.0.0.1:{s.ports['gcs_client']}" for s in sims], store=store,
        hazard_map=load_map("default"), config=config,
        options=ServiceOptions(sysid=SERVICE_SYSID), work_in=work_in,
    ).start()  # fmt: skip
    try:
        sessions = []
        for sim, operator in zip(sims, operators, strict=True):
            vehicle = 1 + sim.instance
            MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(MISSION)))
            while (session := service.session(vehicle)) is None:
                time.sleep(0.1)
            sessions.append(session)
        for session in sessions:
            assert session.assessed.wait(300.0), "no assessment"
        params = [ParamClient(o, 1 + s.instance) for s, o in zip(sims, operators, strict=True)]
        alone = [x for _ in range(rounds) for x in round_latencies(sessions, params[:1])]
        together = [x for _ in range(rounds) for x in round_latencies(sessions, params)]
    finally:
        service.stop()
        store.dispose()
    return {"one vehicle": _row(alone), f"{VEHICLES} at once": _row(together)}


def _row(samples: list[tuple[float, float, float]]) -> dict:
    """Stats of the totals, and the medians and p95s of their parts: onset -> detection (the
    gusts: under ``city`` a 10 m/s W20 on the ground is a Dryden box that crosses the 8 m/s
    threshold only at some draws), the service's response (detection -> verified), and of that
    detection -> upload start (deadline, records) and the upload."""
    total, detection, upload = (np.array(x) for x in zip(*samples, strict=True))
    parts = {"detection": detection, "response": total - detection,
             "to_upload": total - detection - upload, "upload": upload}  # fmt: skip
    row = stats(list(total))
    for name, part in parts.items():
        row[f"{name}_median_ms"] = stats(list(part))["median_ms"]
        row[f"{name}_p95_ms"] = stats(list(part))["p95_ms"]
    return {**row, "samples_ms": [[1000.0 * x for x in sample] for sample in samples]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    add_load_options(parser)
    args = parser.parse_args()
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # as ``prreach-gcs serve`` does
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as logs, contextlib.ExitStack() as stack:
        sims = [stack.enter_context(running_sim(Path(logs), extra_args=("--home", HOME)))
                for _ in range(VEHICLES)]  # fmt: skip
        operators = [
            stack.enter_context(
                MavlinkEndpoint(
                    s.ports["api_client"],
                    ("127.0.0.1", s.ports["api_vehicle"]),
                    sysid=250,
                    compid=190,
                )
            )
            for s in sims
        ]
        for operator in operators:
            assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0)
        stack.enter_context(cpu_hogs(args.hogs, seconds=3600.0))
        results = {
            mode: measure(sims, operators, mode, args.rounds, Path(logs)) for mode in args.work_in
        }
    together = f"{VEHICLES} at once"
    ratios = {m: r[together]["median_ms"] / r["one vehicle"]["median_ms"]
              for m, r in results.items()}  # fmt: skip
    report = {
        "benchmark": "wind onset on 1 or 3 vehicles at once -> first verified set on each",
        "transport": "loopback UDP MAVLink, simulator speed 1, one service process",
        "targets_ms": {"p95_three_at_once": 500},
        "background_cpu_processes": args.hogs,
        "load_average_before_after": [load_before[0], os.getloadavg()[0]],
        "machine": platform.platform(),
        "results": results,
        "median_ratio_three_vs_one": ratios,
    }
    print(f"{'work in':>10} {'hazards':>12} {'n':>4} {'median ms':>10} {'p95 ms':>8} {'max ms':>8}"
          "  detect / response (to upload / upload), median and p95 ms")  # fmt: skip
    for mode, rows in results.items():
        for name, row in rows.items():
            detect, response, to_upload, upload = (
                f"{row[f'{part}_median_ms']:.0f} {row[f'{part}_p95_ms']:.0f}"
                for part in ("detection", "response", "to_upload", "upload"))  # fmt: skip
            parts = f"{detect} / {response} ({to_upload} / {upload})"
            print(f"{mode:>10} {name:>12} {row['n']:>4} {row['median_ms']:10.0f} "
                  f"{row['p95_ms']:8.0f} {row['max_ms']:8.0f}  {parts}")  # fmt: skip
        print(f"{mode:>10} median ratio, {VEHICLES} at once vs one: {ratios[mode]:.2f}")
    print(f"{args.hogs} CPU-bound background processes; load average {load_before[0]:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after")  # fmt: skip
    save_report("fleet_response", report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

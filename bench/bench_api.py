"""REST API benchmark: requests per second and p50 / p99 over loopback, beside /healthz.

Starts ``prreach-gcs serve --mavlink none --http 127.0.0.1:PORT`` on a fresh SQLite database in
a subprocess (the load generator must not share the server's GIL), submits every sample mission
through ``POST /api/v1/assessments`` and times each from POST to ``done``, seeds a few thousand
events, then drives three routes at 1 and 32 concurrent keep-alive clients (``wrk`` when it is
on PATH, else asyncio + httpx: ``bench/loadgen.py``): ``/healthz`` (the baseline), a stored
assessment (``GET /api/v1/assessments/{id}``, its whole result document) and a list query
(``GET /api/v1/events?vehicle_id=..&limit=50``).  Each cell is bounded by a request count and
a time limit, after a warm-up of ``--warmup`` seconds at the same concurrency that is not
counted (the connections opened, the route's statements compiled and cached: a short cell's
p99 was otherwise its start), and reports the server process's CPU time per request (all its
threads): on a shared machine the latencies are the machine's, the CPU per request is the API's.

``--response N`` then measures what API load does to the hazard response: the simulator, the
ground service and the API in this process (as ``serve`` runs them), ``N`` wind onsets to a
verified gain set (``bench_response.trial``) without load, ``N`` while the same load generator
drives the API with 32 clients, and ``N`` under that load with an API that does not give way
to responses (the baseline), interleaved; medians from onset and from detection (the
service's part: under ``city`` the gusts crossing the detector's threshold add a wait that
no load changes) and their ratios, in the same run.
Prints tables and writes ``bench/results/api.json``.  Run from the project root:

    python bench/bench_api.py [--requests 2000] [--seconds 20] [--warmup 2]
                              [--missions a.plan ...] [--response 10]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import psutil
from bench_response import HOME, MISSION, SERVICE_SYSID, Trial, trial  # scripts run from bench/
from loadgen import GENERATOR, background_load, drive, warm_up
from timing import stats

from prreach_gcs.api import create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.api.settings import ApiSettings
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.link import CommandClient, MavlinkEndpoint, MissionClient, ParamClient, wait_for
from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.fleet import GroundFleet
from prreach_gcs.service.server import SWITCH_INTERVAL_S, GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import EventKind, create_store
from prreach_gcs.store.access import create_token
from sim.harness import running_sim

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted(p for p in (ROOT / "missions").iterdir() if p.suffix in (".plan", ".waypoints"))
CONCURRENCY = (1, 32)
SEEDED_EVENTS = 5000


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def start_server(db: str, port: int, log: Path) -> subprocess.Popen:
    command = [sys.executable, "-m", "prreach_gcs.cli", "serve", "--mavlink", "none",
               "--http", f"127.0.0.1:{port}", "--db", db]  # fmt: skip
    with open(log, "wb") as out:
        server = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 180  # a loaded shared machine takes a minute
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).status_code == 200:
                return server
        except httpx.HTTPError:
            time.sleep(0.2)
    server.kill()
    raise RuntimeError(f"the server did not start:\n{log.read_text()}")


def post_to_done(client: httpx.Client, path: Path, timeout_s: float) -> dict:
    media_type = "application/json" if path.suffix == ".plan" else "text/plain"
    started = time.monotonic()
    answer = client.post(
        "/api/v1/assessments",
        params={"name": path.name},
        content=path.read_bytes(),
        headers={"content-type": media_type},
    )
    answer.raise_for_status()
    location = answer.headers["location"]
    while time.monotonic() - started < timeout_s:
        detail = client.get(location).json()
        if detail["status"] in ("done", "failed"):
            return {
                "mission": path.name,
                "id": detail["id"],
                "status": detail["status"],
                "verdict": detail["verdict"],
                "post_to_done_s": time.monotonic() - started,
            }
        time.sleep(0.1)
    return {"mission": path.name, "id": answer.json()["id"], "status": "timeout",
            "verdict": None, "post_to_done_s": None}  # fmt: skip


def response_under_load(trials: int, clients: int) -> dict:
    """Wind onset -> verified gain set without API load, under API load with the API giving
    way to responses (as served), and under load without giving way (``give_way_s=0``, the
    baseline); the three interleaved, trial by trial, on one service."""
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # as ``prreach-gcs serve`` does
    config = ServiceConfig(assessment=AssessmentConfig(period_steps=20, horizon=10))
    arms: dict[str, list[Trial]] = {"without_load": [], "under_load": [],
                                    "under_load_not_giving_way": []}  # fmt: skip
    with (
        tempfile.TemporaryDirectory() as tmp,
        running_sim(Path(tmp), extra_args=("--home", HOME)) as sim,
    ):
        store = create_store(f"sqlite:///{tmp}/response.db")
        _, token = create_token(store, name="load", role="regulator")
        vehicle = 1 + sim.instance
        service = GroundService(
            [f"udpin:127.0.0.1:{sim.ports['gcs_client']}"],
            store=store, hazard_map=load_map("default"), config=config,
            options=ServiceOptions(sysid=SERVICE_SYSID),
        ).start()  # fmt: skip
        fleet = GroundFleet(service)
        apis = {
            "under_load": ApiServer(create_app(store=store, fleet=fleet), "127.0.0.1", 0),
            "under_load_not_giving_way": ApiServer(
                create_app(ApiSettings(give_way_s=0), store=store, fleet=fleet), "127.0.0.1", 0
            ),
        }
        for api in apis.values():
            api.start()
        gc.freeze()  # as ``prreach-gcs serve`` does once started
        link = MavlinkEndpoint(
            sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
        )
        try:
            assert wait_for(link, lambda m: m.name == "HEARTBEAT", 15.0)
            params, commands = ParamClient(link, vehicle), CommandClient(link, vehicle)
            MissionClient(link, vehicle).upload(link_items_from_mission(load_mission(MISSION)))
            while (session := service.session(vehicle)) is None:
                time.sleep(0.1)
            assert session.assessed.wait(120.0), "no assessment"
            (assessment,) = store.assessments(vehicle_id=session.vehicle_id)
            paths = [
                f"/api/v1/assessments/{assessment.id}",
                f"/api/v1/events?vehicle_id={session.vehicle_id}&limit=50",
                f"/api/v1/vehicles/{session.vehicle_id}",
            ]
            for _ in range(trials):
                arms["without_load"].append(trial(Cause.WIND, session, params, commands))
                for arm, api in apis.items():
                    with background_load([api.url + path for path in paths], token, clients):
                        time.sleep(1.0)  # the load is on
                        arms[arm].append(trial(Cause.WIND, session, params, commands))
        finally:
            link.close()
            for api in apis.values():
                api.stop()
            service.stop()
            store.dispose()
    report: dict = {"clients": clients}
    for arm, runs in arms.items():
        report[arm] = {
            "onset_to_verified": stats([run.onset_to_verified_s for run in runs]),
            "detection_to_verified": stats([run.detection_to_verified_s for run in runs]),
        }
    for part in ("onset_to_verified", "detection_to_verified"):
        idle = report["without_load"][part]["median_ms"]
        report[f"{part}_median_ratio"] = {
            arm: report[arm][part]["median_ms"] / idle for arm in apis
        }
    return report


def with_server_cpu(server: psutil.Process, cell) -> dict:
    """``cell()``'s row, with the server's CPU time per request (user + system, all its
    threads): what a request costs, whatever else the machine is running."""
    before = server.cpu_times()
    row = cell()
    after = server.cpu_times()
    cpu_s = (after.user - before.user) + (after.system - before.system)
    return {**row, "server_cpu_ms_per_request": 1e3 * cpu_s / max(row["n"] + row["errors"], 1)}


def seed_events(store, vehicle_id: int) -> None:
    for n in range(SEEDED_EVENTS):
        kind = EventKind.RISK_TO_GO if n % 2 else EventKind.HAZARD_DETECTED
        store.record_event(kind, vehicle_id=vehicle_id, details={"n": n, "cause": "wind"})


def print_response(response: dict) -> None:
    print(f"\n{'wind response, ms':>26} {'n':>4} {'onset->verified median':>23} {'p95':>6} "
          f"{'detection->verified median':>27} {'p95':>6}")  # fmt: skip
    for arm in ("without_load", "under_load", "under_load_not_giving_way"):
        onset, detection = (
            response[arm]["onset_to_verified"],
            response[arm]["detection_to_verified"],
        )
        print(f"{arm:>26} {onset['n']:>4} {onset['median_ms']:23.0f} {onset['p95_ms']:6.0f} "
              f"{detection['median_ms']:27.0f} {detection['p95_ms']:6.0f}")  # fmt: skip
    for part in ("onset_to_verified", "detection_to_verified"):
        ratios = response[f"{part}_median_ratio"]
        print(f"median ratio over without load, {part}: " + ", ".join(
            f"{arm} {ratio:.2f}" for arm, ratio in ratios.items()))  # fmt: skip
    print(f"({response['clients']} API clients)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=2000, help="per cell (route x clients)")
    parser.add_argument("--seconds", type=float, default=20.0, help="time limit per cell")
    parser.add_argument("--warmup", type=float, default=2.0, help="uncounted seconds per cell")
    parser.add_argument("--missions", nargs="*", type=Path, default=MISSIONS)
    parser.add_argument("--mission-timeout", type=float, default=600.0)
    parser.add_argument("--response", type=int, default=0, metavar="N",
                        help="N wind responses without and with API load (0: skip)")  # fmt: skip
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        db = f"sqlite:///{tmp}/bench.db"
        store = create_store(db)
        _, operator = create_token(store, name="bench-operator", role="operator", operator="acme")
        _, regulator = create_token(store, name="bench-regulator", role="regulator")
        vehicle = store.upsert_vehicle("udpin:127.0.0.1:14550#1", system_id=1)
        seed_events(store, vehicle.id)
        store.dispose()
        port = free_port()
        server = start_server(db, port, Path(tmp) / "serve.log")
        base = f"http://127.0.0.1:{port}"
        try:
            auth = {"Authorization": f"Bearer {operator}"}
            with httpx.Client(base_url=base, timeout=30, headers=auth) as client:
                missions = [post_to_done(client, p, args.mission_timeout) for p in args.missions]
            done = [m for m in missions if m["status"] == "done"]
            if not done:
                raise RuntimeError(f"no mission was assessed: {missions}")
            routes = {
                "/healthz": f"{base}/healthz",
                "stored assessment": f"{base}/api/v1/assessments/{done[0]['id']}",
                "list query": f"{base}/api/v1/events?vehicle_id={vehicle.id}&limit=50",
            }
            served = psutil.Process(server.pid)

            def cell(url: str, clients: int) -> dict:
                warm_up(url, regulator, clients, args.warmup)  # not in the row, CPU included
                return with_server_cpu(served, lambda: drive(
                    url, regulator, clients, args.requests, args.seconds))  # fmt: skip

            load = {
                route: [cell(url, clients) for clients in CONCURRENCY]
                for route, url in routes.items()
            }
        finally:
            server.terminate()
            server.wait(30)
    response = response_under_load(args.response, max(CONCURRENCY)) if args.response else None
    report = {
        "benchmark": "REST API over loopback HTTP/1.1 (uvicorn, SQLite), server in its own process",
        "targets": {
            "stored assessment p99 ms at 32 clients": 20,
            "hazard response median under API load / without": 1.10,
        },
        "load_generator": GENERATOR,
        "machine": platform.platform(),
        "load_average_at_end": os.getloadavg(),
        "seeded_events": SEEDED_EVENTS,
        "warmup_s_per_cell": args.warmup,
        "load": load,
        "missions": missions,
        "response_under_load": response,
    }
    baseline = {row["clients"]: row for row in load["/healthz"]}
    print(f"load generator: {GENERATOR}; load average {os.getloadavg()[0]:.1f} at the end")
    print(f"{'route':>18} {'clients':>7} {'n':>6} {'errors':>6} {'req/s':>8} {'p50 ms':>8} "
          f"{'p99 ms':>8} {'vs /healthz req/s':>18} {'server CPU ms/req':>18}")  # fmt: skip
    for route, rows in load.items():
        for row in rows:
            ratio = row["requests_per_s"] / baseline[row["clients"]]["requests_per_s"]
            print(f"{route:>18} {row['clients']:>7} {row['n']:>6} {row['errors']:>6} "
                  f"{row['requests_per_s']:8.0f} "
                  f"{row['p50_ms']:8.2f} {row['p99_ms']:8.2f} {ratio:18.2f} "
                  f"{row['server_cpu_ms_per_request']:18.2f}")  # fmt: skip
    print(f"\n{'mission':>40} {'status':>8} {'verdict':>8} {'POST to done s':>15}")
    for m in missions:
        seconds = "-" if m["post_to_done_s"] is None else f"{m['post_to_done_s']:.1f}"
        print(f"{m['mission']:>40} {m['status']:>8} {m['verdict'] or '-':>8} {seconds:>15}")
    if response is not None:
        print_response(response)
    out = ROOT / "bench" / "results" / "api.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

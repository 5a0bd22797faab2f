"""Batch assessment throughput: serially, on local Dask clusters of 1 and 2 workers, and
through a ``dask scheduler`` with two ``dask worker`` processes, on the same seeded missions.

Missions are generated over the embedded Center City East map (seeded): a random home inside
the map, a take-off, two to four waypoints within ``--spread`` metres, and a landing, written
as QGroundControl ``.plan`` files.  Every mode assesses every mission with
:func:`prreach_gcs.batch.assess_text` (what ``prreach-gcs assess`` runs) and, for the Dask
modes, :func:`prreach_gcs.batch.run_batch`, which stores the results in a fresh SQLite file.
Also measured: each task's compute time on its worker (the cost per mission), and the bytes a
task ships (arguments, result) against the map scattered once per worker.  Prints a table,
writes ``bench/results/batch.json``.  Run from the project root:

    python bench/bench_batch.py [--missions 200] [--no-gains] [--seed 7]

The machine is shared: read ratios measured in one run, not absolute rates across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from dask.distributed import Client, get_task_stream

from prreach_gcs.batch import assess_text, local_client, read_sources, run_batch
from prreach_gcs.maps import load_map
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.store import create_store

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results" / "batch.json"
CRUISE_M_S = 5.0
ALTITUDE_M = 40.0


def generate_missions(named: NamedMap, count: int, seed: int, spread_m: float, out: Path):
    """``count`` seeded ``.plan`` files over ``named``'s extent; their paths."""
    rng = np.random.default_rng(seed)
    xmin, xmax, ymin, ymax = named.extent
    margin = spread_m + 50.0
    paths = []
    for index in range(count):
        home = rng.uniform([xmin + margin, ymin + margin], [xmax - margin, ymax - margin])
        legs = rng.integers(2, 5)
        points = [home, *(home + rng.uniform(-spread_m, spread_m, 2) for _ in range(legs))]
        geo = [named.frame.to_wgs84(north, east) for north, east in points]
        items = [_item(1, 22, geo[0])]
        items += [_item(i + 2, 16, point) for i, point in enumerate(geo[1:])]
        items.append(_item(len(items) + 1, 21, geo[-1], altitude_m=0.0))
        plan = {
            "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2},
            "mission": {
                "version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": CRUISE_M_S,
                "hoverSpeed": CRUISE_M_S, "globalPlanAltitudeMode": 1, "items": items,
                "plannedHomePosition": [float(geo[0][0]), float(geo[0][1]), 12.0],
            },
        }  # fmt: skip
        path = out / f"center-city-{seed}-{index:04d}.plan"
        path.write_text(json.dumps(plan), encoding="utf-8")
        paths.append(str(path))
    return paths


def _item(jump_id: int, command: int, point, *, altitude_m: float = ALTITUDE_M) -> dict:
    latitude, longitude = round(float(point[0]), 7), round(float(point[1]), 7)
    return {
        "type": "SimpleItem", "autoContinue": True, "command": command, "doJumpId": jump_id,
        "frame": 3, "AltitudeMode": 1, "Altitude": altitude_m, "AMSLAltAboveTerrain": None,
        "params": [0, 0, 0, None, latitude, longitude, altitude_m],
    }  # fmt: skip


def serial(paths, named, config) -> dict:
    started = time.perf_counter()
    risks = []
    for path in paths:
        outcome = assess_text(path, Path(path).read_text(), named, config, CRUISE_M_S)
        risks.append(None if outcome.assessment is None else outcome.assessment.risk)
    return {"wall_s": time.perf_counter() - started, "risks": risks}


def on_cluster(client: Client, paths, named, config, work: Path, label: str) -> dict:
    store = create_store(f"sqlite:///{work / f'{label}.db'}")
    try:
        started = time.perf_counter()
        with get_task_stream(client) as stream:
            report = run_batch(read_sources(paths), client=client, named=named, config=config,
                               store=store, cruise_speed_m_s=CRUISE_M_S)  # fmt: skip
        wall_s = time.perf_counter() - started
    finally:
        store.dispose()
    computes = [
        s["stop"] - s["start"]
        for task in stream.data
        if task["key"].startswith("assess-")
        for s in task["startstops"]
        if s["action"] == "compute"
    ]
    risks = [None if o.assessment is None else o.assessment.risk for o in report.outcomes]
    return {
        "wall_s": wall_s,
        "workers": len(client.scheduler_info()["workers"]),
        "task_compute_median_s": statistics.median(computes),
        "failed": len(report.failed),
        "risks": risks,
        "results_bytes_median": statistics.median(len(pickle.dumps(o)) for o in report.outcomes),
    }


def local(workers: int, paths, named, config, work: Path) -> dict:
    started = time.perf_counter()
    client = local_client(workers)
    startup_s = time.perf_counter() - started
    try:
        result = on_cluster(client, paths, named, config, work, f"local-{workers}")
    finally:
        cluster = client.cluster
        client.close()
        cluster.close()
    return {**result, "cluster_start_s": startup_s}


def scheduler(paths, named, config, work: Path) -> dict:
    dask = str(Path(sys.executable).with_name("dask"))
    scheduler_file = work / "scheduler.json"
    started = time.perf_counter()
    processes = [
        subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                          "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ]  # fmt: skip
    try:
        while not scheduler_file.exists() or not scheduler_file.read_text():
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        for name in ("w1", "w2"):
            processes.append(
                subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                  "--name", name, "--local-directory", str(work)],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            )  # fmt: skip
        with Client(address) as client:
            client.wait_for_workers(2, timeout=120)
            startup_s = time.perf_counter() - started
            result = on_cluster(client, paths, named, config, work, "scheduler")
    finally:
        for process in reversed(processes):
            process.terminate()
            process.wait(timeout=30)
    return {**result, "cluster_start_s": startup_s}


def shipped_bytes(paths, named, config) -> dict:
    """Bytes per task (pickled arguments without the map) and of the map sent per worker."""
    arguments = [
        len(pickle.dumps((path, Path(path).read_text(), config, CRUISE_M_S))) for path in paths
    ]
    return {
        "task_arguments_bytes_median": statistics.median(arguments),
        "map_bytes_once_per_worker": len(pickle.dumps(named)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=200)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--spread", type=float, default=300.0, help="waypoint spread (m)")
    parser.add_argument("--no-gains", action="store_true", help="skip PRR-offline solves")
    args = parser.parse_args()
    named = load_map("default")
    config = AssessmentConfig(solve_gains=not args.no_gains)
    with tempfile.TemporaryDirectory(prefix="prreach-bench-batch-") as tmp:
        work = Path(tmp)
        (work / "missions").mkdir()
        paths = generate_missions(named, args.missions, args.seed, args.spread, work / "missions")
        results = {
            "serial": serial(paths, named, config),
            "local-1": local(1, paths, named, config, work),
            "local-2": local(2, paths, named, config, work),
            "scheduler-2": scheduler(paths, named, config, work),
        }
        shipped = shipped_bytes(paths[:50], named, config)
    reference = results["serial"]["risks"]
    for result in results.values():
        result["missions_per_min"] = 60.0 * args.missions / result["wall_s"]
        result["speedup_vs_serial"] = results["serial"]["wall_s"] / result["wall_s"]
        result["max_risk_difference"] = max(
            abs(a - b) for a, b in zip(result.pop("risks"), reference, strict=True)
            if a is not None and b is not None
        )  # fmt: skip
    document = {
        "missions": args.missions, "seed": args.seed, "spread_m": args.spread,
        "solve_gains": config.solve_gains, "cpus": os.cpu_count(),
        "machine": platform.platform(), "python": platform.python_version(),
        "modes": results, **shipped,
    }  # fmt: skip
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(document, indent=1) + "\n")
    print_table(document)
    return 0


def print_table(document: dict) -> None:
    print(f"{document['missions']} seeded Center City missions (seed {document['seed']}, "
          f"gains {'solved' if document['solve_gains'] else 'skipped'}), "
          f"{document['cpus']} CPUs")  # fmt: skip
    print(f"{'mode':<12} {'workers':>7} {'wall s':>8} {'missions/min':>13} {'vs serial':>9} "
          f"{'task median s':>13} {'start s':>7} {'max |dr|':>9}")  # fmt: skip
    for name, r in document["modes"].items():
        print(f"{name:<12} {r.get('workers', 1):>7} {r['wall_s']:8.1f} "
              f"{r['missions_per_min']:13.1f} {r['speedup_vs_serial']:8.2f}x "
              f"{r.get('task_compute_median_s', r['wall_s'] / document['missions']):13.3f} "
              f"{r.get('cluster_start_s', 0.0):7.1f} {r['max_risk_difference']:9.1e}")  # fmt: skip
    print(
        f"bytes per task: arguments {document['task_arguments_bytes_median']:.0f} (median), "
        f"result {document['modes']['local-2']['results_bytes_median']:.0f} (median); "
        f"map {document['map_bytes_once_per_worker']} once per worker"
    )
    print(f"written to {RESULTS.relative_to(ROOT)}")


if __name__ == "__main__":
    sys.exit(main())

"""Assessment benchmark: the delivery mission from the CLI and in a warm process, and scaling.

Prints a table and writes ``bench/results/assess.json``.  Run from the project root:

    python bench/bench_assess.py [--repeats 3] [--baseline DIR]

* CLI: ``prreach-gcs assess missions/center_city_east_delivery.plan`` as a fresh process,
  start-up included: wall time and CPU time (user + system; on a shared machine the wall
  time waits for a core, the CPU time does not).
* Warm: :func:`assess_mission` again in this process (map loaded, imports done), at 1x, 4x and
  16x the delivery route (its waypoints flown back and forth), per window too: linear cost
  is a constant time per window.
* ``--baseline DIR``: a checkout of an earlier version (e.g. ``git worktree add DIR <rev>``);
  its CLI runs in the same session for a ratio, and its nominal leg risks are compared with
  ours (they must agree to 1e-12).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from timing import stats  # bench/timing.py: scripts run from bench/ on sys.path

from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import assess_mission

ROOT = Path(__file__).resolve().parents[1]
MISSION = "missions/center_city_east_delivery.plan"


def cli_run(source: Path, out_json: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one ``assess`` process run from ``source``."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "prreach_gcs.cli", "assess", MISSION, "--json", str(out_json)],
        cwd=source, env=env, capture_output=True, check=False, timeout=900,
    )  # fmt: skip
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def nominal_difference(ours: Path, theirs: Path) -> float:
    """Largest relative difference of the nominal-gain leg risks of two assessment JSONs."""
    a, b = (json.loads(p.read_text(encoding="utf-8")) for p in (ours, theirs))
    worst = 0.0
    for leg_a, leg_b in zip(a["legs"], b["legs"], strict=True):
        for cause, outcomes in leg_a["risk"]["nominal"].items():
            for outcome, risk in outcomes.items():
                other = leg_b["risk"]["nominal"][cause][outcome]
                worst = max(worst, abs(risk - other) / max(abs(risk), 1e-300))
    return worst


def longer(mission, factor: int):
    """The mission with its waypoints flown back and forth: about ``factor`` times the route."""
    first, *waypoints, last = mission.items
    route = list(waypoints)
    for lap in range(1, factor):
        route += waypoints[::-1][1:] if lap % 2 else waypoints[1:]
    return replace(mission, items=(first, *route, last))


def warm(repeats: int) -> dict:
    named = load_map("default")
    mission = load_mission(ROOT / MISSION)
    out = {}
    for factor in (1, 4, 16):
        flown = longer(mission, factor) if factor > 1 else mission
        times, cpu, windows = [], [], 0
        for _ in range(repeats if factor < 16 else 1):
            started, started_cpu = time.perf_counter(), time.process_time()
            result = assess_mission(flown, named.maps, named.frame, map_name=named.name)
            times.append(time.perf_counter() - started)
            cpu.append(time.process_time() - started_cpu)
            windows = result.windows
        per_window = 1000 * float(np.median(cpu)) / windows
        out[f"{factor}x"] = {"wall": stats(times), "cpu": stats(cpu), "windows": windows,
                             "cpu_ms_per_window": per_window}  # fmt: skip
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", type=Path, help="checkout of an earlier version")
    args = parser.parse_args()
    results: dict = {"machine": platform.platform(), "load_average": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        sources = {"ours": ROOT} | ({"baseline": args.baseline} if args.baseline else {})
        cli: dict[str, dict] = {}
        for _ in range(args.repeats):  # interleaved, so both see the same load
            for name, source in sources.items():
                wall, cpu = cli_run(source.resolve(), Path(tmp) / f"{name}.json")
                cli.setdefault(name, {"wall": [], "cpu": []})
                cli[name]["wall"].append(wall)
                cli[name]["cpu"].append(cpu)
        results["cli"] = {
            name: {"wall": stats(t["wall"]), "cpu": stats(t["cpu"])} for name, t in cli.items()
        }
        if args.baseline:
            results["nominal_max_relative_difference"] = nominal_difference(
                Path(tmp) / "ours.json", Path(tmp) / "baseline.json"
            )
    results["warm"] = warm(args.repeats)
    print_table(results)
    out = ROOT / "bench" / "results" / "assess.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    print(f"\nwrote {out.relative_to(ROOT)}")
    return 0


def print_table(results: dict) -> None:
    print(f"\nprreach-gcs assess {MISSION} (fresh process, start-up included; load average "
          f"{results['load_average'][0]:.1f})")  # fmt: skip
    print(f"{'version':<10}{'n':>4}{'wall median s':>15}{'cpu median s':>14}")
    for name, row in results["cli"].items():
        print(f"{name:<10}{row['wall']['n']:>4}{row['wall']['median_ms'] / 1e3:>15.2f}"
              f"{row['cpu']['median_ms'] / 1e3:>14.2f}")  # fmt: skip
    if "baseline" in results["cli"]:
        ours, base = results["cli"]["ours"], results["cli"]["baseline"]
        wall = base["wall"]["median_ms"] / ours["wall"]["median_ms"]
        cpu = base["cpu"]["median_ms"] / ours["cpu"]["median_ms"]
        difference = results["nominal_max_relative_difference"]
        print(f"ratio baseline / ours: wall {wall:.1f}x, cpu {cpu:.1f}x; nominal leg risks "
              f"differ by at most {difference:.1e} (relative)")  # fmt: skip
    print("\nWarm process (assess_mission, map loaded), the route flown back and forth")
    print(f"{'length':<8}{'windows':>8}{'wall median s':>15}{'cpu median s':>14}"
          f"{'cpu ms/window':>15}")  # fmt: skip
    for factor, row in results["warm"].items():
        wall, cpu = row["wall"]["median_ms"] / 1e3, row["cpu"]["median_ms"] / 1e3
        print(f"{factor:<8}{row['windows']:>8}{wall:>15.2f}{cpu:>14.2f}"
              f"{row['cpu_ms_per_window']:>15.2f}")  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())

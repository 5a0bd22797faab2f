"""Assessment benchmark: the delivery mission from the CLI and in a warm process, and scaling.

Prints a table and writes ``bench/results/assess.json``.  Run from the project root:

    python bench/bench_assess.py [--repeats 3] [--baseline DIR]

* CLI: ``prreach-gcs assess missions/center_city_east_delivery.plan`` as a fresh process,
  start-up included, with the PRR-offline gain solves and with ``--no-gains``: wall time and
  CPU time (user + system; on a shared machine the wall time waits for a core, the CPU time
  does not).
* Warm: :func:`assess_mission` in a process that has assessed the mission once already (map
  loaded, imports done, as in the service), at 1x, 4x and 16x the delivery route (its
  waypoints flown back and forth), per window too: linear cost is a constant time per
  window.  Each length runs in a process of its own, so its peak RSS is its own.
* ``--hazard-model MODEL``: our runs assess with that hazard model (``uniform`` or ``city``;
  the baseline's with its own default), so the cost of a model is measured against today's.
* ``--baseline DIR``: a checkout of an earlier version (e.g. ``git archive REV | tar -x -C
  DIR``); its CLI and warm runs go in the same session, interleaved, for ratios, and its leg
  risks (nominal and PRR gains) are compared with ours (they must agree to 1e-12).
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

from timing import stats  # bench/timing.py: scripts run from bench/ on sys.path

ROOT = Path(__file__).resolve().parents[1]
MISSION = "missions/center_city_east_delivery.plan"
FACTORS = (1, 4, 16)
VARIANTS = {"gains": [], "no-gains": ["--no-gains"]}


def cli_run(source: Path, out_json: Path, extra: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one ``assess`` process run from ``source``."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "prreach_gcs.cli", "assess", MISSION, "--json", str(out_json),
         *extra],
        cwd=source, env=env, capture_output=True, check=False, timeout=900,
    )  # fmt: skip
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def leg_difference(ours: Path, theirs: Path) -> float:
    """Largest relative difference of the leg risks (every gains, cause and outcome)."""
    a, b = (json.loads(p.read_text(encoding="utf-8")) for p in (ours, theirs))
    worst = 0.0
    for leg_a, leg_b in zip(a["legs"], b["legs"], strict=True):
        for gains, causes in leg_a["risk"].items():
            for cause, outcomes in causes.items():
                for outcome, risk in outcomes.items():
                    other = leg_b["risk"][gains][cause][outcome]
                    worst = max(worst, abs(risk - other) / max(abs(risk), 1e-300))
    return worst


def longer(mission, factor: int):
    """The mission with its waypoints flown back and forth: about ``factor`` times the route."""
    first, *waypoints, last = mission.items
    route = list(waypoints)
    for lap in range(1, factor):
        route += waypoints[::-1][1:] if lap % 2 else waypoints[1:]
    return replace(mission, items=(first, *route, last))


def child(factor: int, repeats: int, gains: bool, hazard_model: str | None) -> None:
    """One warm measurement (run in a process of its own): print its JSON on stdout."""
    from prreach_gcs.maps.registry import load_map
    from prreach_gcs.mission import load_mission
    from prreach_gcs.service.assessment import AssessmentConfig, assess_mission

    named = load_map("default")
    mission = load_mission(ROOT / MISSION)
    config = AssessmentConfig(solve_gains=gains)
    if hazard_model:
        config = replace(config, hazard_model=hazard_model)
    assess_mission(mission, named.maps, named.frame, config=config)  # warm: imports, caches
    rss_warm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    flown = longer(mission, factor) if factor > 1 else mission
    times, cpu, windows = [], [], 0
    for _ in range(repeats):
        started, started_cpu = time.perf_counter(), time.process_time()
        result = assess_mission(flown, named.maps, named.frame, config=config)
        times.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
        windows = result.windows
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"wall": stats(times), "cpu": stats(cpu), "windows": windows,
                      "peak_rss_mb": rss, "peak_rss_warm_1x_mb": rss_warm}))  # fmt: skip


def warm_run(source: Path, factor: int, repeats: int, gains: bool, model: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(source)}
    command = [sys.executable, str(Path(__file__).resolve()), "--child", str(factor),
               "--repeats", str(repeats), *model] + ([] if gains else ["--no-gains"])  # fmt: skip
    done = subprocess.run(command, cwd=source, env=env, capture_output=True, text=True,
                          check=True, timeout=3600)  # fmt: skip
    row = json.loads(done.stdout.strip().splitlines()[-1])
    row["cpu_ms_per_window"] = row["cpu"]["median_ms"] / row["windows"]
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", type=Path, help="checkout of an earlier version")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--no-gains", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--hazard-model", choices=("uniform", "city"))
    args = parser.parse_args()
    if args.child:
        child(args.child, args.repeats, not args.no_gains, args.hazard_model)
        return 0
    results: dict = {"machine": platform.platform(), "load_average": [os.getloadavg()],
                     "hazard_model_ours": args.hazard_model or "default"}  # fmt: skip
    sources = {"ours": ROOT} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    model = {"ours": ["--hazard-model", args.hazard_model] if args.hazard_model else []}
    with tempfile.TemporaryDirectory() as tmp:
        cli: dict = {}
        for _ in range(args.repeats):  # interleaved, so both see the same load
            for variant, extra in VARIANTS.items():
                for name, source in sources.items():
                    out = Path(tmp) / f"{name}-{variant}.json"
                    wall, cpu = cli_run(source, out, [*extra, *model.get(name, [])])
                    entry = cli.setdefault(variant, {}).setdefault(name, {"wall": [], "cpu": []})
                    entry["wall"].append(wall)
                    entry["cpu"].append(cpu)
        results["load_average"].append(os.getloadavg())
        results["cli"] = {
            variant: {name: {"wall": stats(t["wall"]), "cpu": stats(t["cpu"])}
                      for name, t in by_name.items()}
            for variant, by_name in cli.items()
        }  # fmt: skip
        if args.baseline:
            results["leg_risk_max_relative_difference"] = {
                variant: leg_difference(Path(tmp) / f"ours-{variant}.json",
                                        Path(tmp) / f"baseline-{variant}.json")
                for variant in VARIANTS
            }  # fmt: skip
    results["warm"] = {
        variant: {
            f"{factor}x": {
                name: warm_run(
                    source, factor, args.repeats if factor < 16 else 1, gains, model.get(name, [])
                )
                for name, source in sources.items()
            }
            for factor in FACTORS
        }
        for variant, gains in (("gains", True), ("no-gains", False))
    }
    results["load_average"].append(os.getloadavg())
    print_table(results)
    out = ROOT / "bench" / "results" / "assess.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    print(f"\nwrote {out.relative_to(ROOT)}")
    return 0


def print_table(results: dict) -> None:
    loads = ", ".join(f"{load[0]:.1f}" for load in results["load_average"])
    print(f"\nhazard model of ours: {results['hazard_model_ours']}")
    print(f"\nprreach-gcs assess {MISSION} (fresh process, start-up included; 1-min load "
          f"average at start / after the CLI runs / at the end: {loads})\n")  # fmt: skip
    print("| variant | version | n | wall median s | CPU median s |")
    print("|---|---|---|---|---|")
    for variant, by_name in results["cli"].items():
        for name, row in by_name.items():
            wall, cpu = row["wall"]["median_ms"] / 1e3, row["cpu"]["median_ms"] / 1e3
            print(f"| {variant} | {name} | {row['wall']['n']} | {wall:.2f} | {cpu:.2f} |")
    for variant, by_name in results["cli"].items():
        if "baseline" in by_name:
            ours, base = by_name["ours"], by_name["baseline"]
            wall = base["wall"]["median_ms"] / ours["wall"]["median_ms"]
            cpu = base["cpu"]["median_ms"] / ours["cpu"]["median_ms"]
            difference = results["leg_risk_max_relative_difference"][variant]
            print(f"\n{variant}: baseline / ours: wall {wall:.1f}x, CPU {cpu:.1f}x; leg risks "
                  f"differ by at most {difference:.1e} (relative)")  # fmt: skip
    print("\nWarm process (assess_mission after one assessment, map loaded), the route flown "
          "back and forth; peak RSS of the process\n")  # fmt: skip
    print("| variant | length | version | windows | wall median s | CPU median s | "
          "CPU ms/window | peak RSS MB (after 1x warm-up) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for variant, by_factor in results["warm"].items():
        for factor, by_name in by_factor.items():
            for name, row in by_name.items():
                wall, cpu = row["wall"]["median_ms"] / 1e3, row["cpu"]["median_ms"] / 1e3
                print(f"| {variant} | {factor} | {name} | {row['windows']} | {wall:.3f} | "
                      f"{cpu:.3f} | {row['cpu_ms_per_window']:.2f} | {row['peak_rss_mb']:.0f} "
                      f"({row['peak_rss_warm_1x_mb']:.0f}) |")  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())

"""Fence-check benchmark: the reach set against a geofence on the sample missions.

Prints a table and writes ``bench/results/fence.json``.  Run from the project root:

    python bench/bench_fence.py --baseline DIR [--repeats 5]

``DIR`` is a checkout of an earlier version (e.g. ``git worktree add --detach DIR main``): its
assessment and fence check run in the same session, interleaved with ours, in processes of
their own.  The sample missions carry no geofence, so each gets one built around its route, in
its local frame: an inclusion polygon (the route's bounding box grown by 25 m), an exclusion
circle of 10 m whose centre is 12 m to the left of its longest leg's midpoint (the footprints,
+-5 m and more, enter it) and an exclusion square of 10 m, 40 m to its right (none comes near).
Timed, alternately: an assessment (``--no-gains``) without the fence, and one with it (given to
:func:`assess_mission`, or for a version without that, :func:`check_fence` after it); the
fence's cost is the difference of their medians.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from timing import save_report, stats  # bench/timing.py: scripts run from bench/ on sys.path

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = (
    "missions/center_city_east_short_hop.plan",
    "missions/center_city_east_delivery.plan",
    "missions/center_city_east_dense_blocks.plan",
)


def measure(mission_path: str, repeats: int) -> dict:
    """In this process (whichever ``prreach_gcs`` is on the path): time an assessment without
    and with the fence."""
    import inspect

    import numpy as np

    from prreach_gcs.link import FenceZone
    from prreach_gcs.maps.registry import load_map
    from prreach_gcs.mission import load_mission
    from prreach_gcs.service.assessment import AssessmentConfig, assess_mission

    named = load_map("default")
    frame = named.frame
    mission = load_mission(mission_path)
    config = AssessmentConfig(solve_gains=False)

    def assess(**fence):
        return assess_mission(mission, named.maps, frame, config=config, map_name=named.name,
                              **fence)  # fmt: skip

    def deg(north: float, east: float) -> tuple[float, float]:
        lat, lon, _ = frame.to_wgs84(north, east)
        return float(lat), float(lon)

    legs = assess().legs  # also warms the process's caches (models, maps)
    ends = np.array([[*leg.start_ned_m[:2], *leg.end_ned_m[:2]] for leg in legs])
    points = ends.reshape(-1, 2)
    (n0, e0), (n1, e1) = points.min(axis=0) - 25.0, points.max(axis=0) + 25.0
    longest = max(legs, key=lambda leg: leg.duration_s)
    start, end = longest.start_ned_m[:2], longest.end_ned_m[:2]
    mid = (start + end) / 2.0
    across = np.array([start[1] - end[1], end[0] - start[0]]) / np.linalg.norm(end - start)
    circle, square = mid + 12.0 * across, mid - 40.0 * across
    corners = [square + np.array((dn, de)) for dn, de in ((-5, -5), (-5, 5), (5, 5), (5, -5))]
    zones = [
        FenceZone(True, vertices_deg=(deg(n0, e0), deg(n0, e1), deg(n1, e1), deg(n1, e0))),
        FenceZone(False, center_deg=deg(*circle), radius_m=10.0),
        FenceZone(False, vertices_deg=tuple(deg(*corner) for corner in corners)),
    ]

    def fenced():
        if "fence" in inspect.signature(assess_mission).parameters:  # on the exposure pass
            return assess(fence=zones)
        from prreach_gcs.service.fence_check import check_fence  # an earlier version's

        assessment = assess()  # a second pass over the footprints
        check_fence(assessment, zones, frame)
        return assessment

    plain_s, fenced_s = [], []
    for _ in range(repeats):
        start_s = time.perf_counter()
        assess()
        plain_s.append(time.perf_counter() - start_s)
        start_s = time.perf_counter()
        assessment = fenced()
        fenced_s.append(time.perf_counter() - start_s)
    breaches = assessment.fence_breaches or []
    return {
        "windows": assessment.windows,
        "causes": len(assessment.cases),
        "plain_s": plain_s,
        "fenced_s": fenced_s,
        "breaches": breaches,
        "breach_windows": len({b["window"] for b in breaches}),
        "deepest_m": max((b["outside_m"] for b in breaches), default=0.0),
    }


def fence_ms(run: dict) -> float:
    """The fence's cost: median assessment with it less median without."""
    return stats(run["fenced_s"])["median_ms"] - stats(run["plain_s"])["median_ms"]


def run_in(source: Path, mission: str, repeats: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(source)}
    done = subprocess.run(
        [sys.executable, __file__, "--measure", mission, "--repeats", str(repeats)],
        cwd=ROOT, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(done.stdout.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=False)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--measure", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure, args.repeats)))
        return
    if args.baseline is None:
        parser.error("--baseline DIR is required")
    rows = []
    for mission in MISSIONS:
        base = run_in(args.baseline.resolve(), mission, args.repeats)
        ours = run_in(ROOT, mission, args.repeats)
        rows.append({"mission": mission, "baseline": base, "ours": ours,
                     "same_breaches": base["breaches"] == ours["breaches"]})  # fmt: skip
    load = os.getloadavg()
    print(f"assessment (no gains) with the fence, median of {args.repeats}; "
          f"load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")  # fmt: skip
    print(f"{'mission':44} {'windows':>7} {'plain ms':>17} {'fenced ms':>17} {'fence ms':>15}"
          "  breaches identical, windows, deepest m")  # fmt: skip
    print(f"{'':52} {'base':>8} {'ours':>8} {'base':>8} {'ours':>8} {'base':>7} {'ours':>7}")
    for row in rows:
        base, ours = row["baseline"], row["ours"]
        medians = [stats(run[key])["median_ms"] for key in ("plain_s", "fenced_s")
                   for run in (base, ours)]  # fmt: skip
        print(
            f"{row['mission']:44} {ours['windows']:7d} "
            + " ".join(f"{m:8.1f}" for m in medians)
            + f" {fence_ms(base):7.1f} {fence_ms(ours):7.1f}  {row['same_breaches']}, "
            f"{ours['breach_windows']}, {ours['deepest_m']:.3f}"
        )
    report = {"platform": platform.platform(), "cpus": os.cpu_count(), "load": load,
              "repeats": args.repeats, "rows": rows}  # fmt: skip
    print(f"wrote {save_report('fence', report)}")


if __name__ == "__main__":
    main()

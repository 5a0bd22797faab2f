"""Simulator benchmark: simulated seconds per wall second at full speed, CPU at real time.

Three figures, each while the vehicle flies ``missions/center_city_east_delivery.plan``:

* ``model_only``: the airframe and navigator stepping in-process (no MAVLink);
* ``max_speed``: ``python -m sim --speed inf`` end to end, measured from the ``time_boot_ms``
  of the telemetry a ground station receives;
* ``real_time``: ``--speed 1``, CPU time of the simulator process per wall second (from
  ``/proc``; one core = 100 %).

Run ``python bench/bench_sim.py``; prints a table and writes ``bench/results/sim.json``.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from prreach_gcs.link import (  # noqa: E402
    CommandClient,
    MavlinkEndpoint,
    MissionClient,
    MissionItem,
    wait_for,
)
from prreach_gcs.link.ids import Command  # noqa: E402
from sim.constants import AutoMode, MainMode  # noqa: E402
from sim.flight import FlightMode, Navigator, NavItem  # noqa: E402
from sim.harness import SimPool  # noqa: E402
from sim.params import ParamStore, default_params  # noqa: E402
from sim.vehicle import Vehicle  # noqa: E402

PLAN = ROOT / "missions" / "center_city_east_delivery.plan"
MEASURE_S = 10.0


def plan_items(path: Path) -> list[MissionItem]:
    """MISSION_ITEM_INTs of a QGroundControl plan (SimpleItems only)."""
    items = json.loads(path.read_text())["mission"]["items"]
    out = []
    for seq, item in enumerate(items):
        p = [0.0 if v is None else float(v) for v in item["params"]]
        frame = {0: 5, 3: 6, 10: 11}.get(item["frame"], item["frame"])  # float frames -> INT
        out.append(
            MissionItem(
                seq, frame, item["command"], 0, 1, *p[:4], int(p[4] * 1e7), int(p[5] * 1e7), p[6]
            )
        )
    return out


def model_only() -> dict[str, float]:
    vehicle = Vehicle(np.random.default_rng(0))
    nav = Navigator(vehicle, ParamStore(default_params(1, 10)), lambda s: None, lambda s, t: None)
    nav.set_mission(
        [
            NavItem(0, 22, np.array([0.0, 0.0, -50.0])),
            NavItem(1, 16, np.array([2000.0, 1500.0, -50.0])),
        ]
    )
    nav.set_mode(FlightMode.MISSION)
    nav.arm()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < 3.0:
        nav.update(nav.t_s + 0.01)
        steps += 1
    wall = time.perf_counter() - start
    return {"sim_s_per_wall_s": steps * 0.01 / wall, "step_us": wall / steps * 1e6}


def fly(sim) -> MavlinkEndpoint:
    link = MavlinkEndpoint(
        sim.ports["gcs_client"], ("127.0.0.1", sim.ports["gcs_vehicle"]), sysid=255, compid=190
    )
    assert wait_for(link, lambda m: m.name == "HEARTBEAT", 20.0), sim.log_text()
    sysid = 1 + sim.instance
    MissionClient(link, sysid).upload(plan_items(PLAN))
    commands = CommandClient(link, sysid)
    assert commands.long(Command.COMPONENT_ARM_DISARM, 1.0).accepted
    assert commands.long(Command.DO_SET_MODE, 1.0, MainMode.AUTO, AutoMode.MISSION).accepted
    return link


def sim_rate(link: MavlinkEndpoint) -> float:
    first = last = None
    start = time.monotonic()
    while time.monotonic() - start < MEASURE_S:
        for m in link.poll(0.05):
            if m.name == "ATTITUDE":
                sample = (time.monotonic(), m["time_boot_ms"])
                first = first or sample
                last = sample
    return (last[1] - first[1]) / 1000 / (last[0] - first[0])


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    results: dict[str, object] = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "mission": PLAN.name,
        "measure_wall_s": MEASURE_S,
    }
    results["model_only"] = model_only()
    with tempfile.TemporaryDirectory() as tmp:
        pool = SimPool(Path(tmp))
        try:
            sim = pool.start(speed=float("inf"))
            with fly(sim) as link:
                results["max_speed"] = {"sim_s_per_wall_s": sim_rate(link)}
            sim = pool.start(speed=1.0)
            with fly(sim) as link:
                cpu0, wall0 = cpu_seconds(sim.process.pid), time.monotonic()
                rate = sim_rate(link)
                cpu = (cpu_seconds(sim.process.pid) - cpu0) / (time.monotonic() - wall0)
            results["real_time"] = {"sim_s_per_wall_s": rate, "cpu_percent": 100 * cpu}
        finally:
            pool.close()
    rows = [
        ("model only (in-process)", results["model_only"]["sim_s_per_wall_s"], "-"),
        ("sim --speed inf (UDP)", results["max_speed"]["sim_s_per_wall_s"], "-"),
        (
            "sim --speed 1 (UDP)",
            results["real_time"]["sim_s_per_wall_s"],
            f"{results['real_time']['cpu_percent']:.1f} %",
        ),
    ]
    print(f"{'configuration':<26} {'sim s / wall s':>15} {'CPU':>8}")
    for name, rate, cpu in rows:
        print(f"{name:<26} {rate:>15.1f} {cpu:>8}")
    out = ROOT / "bench" / "results" / "sim.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

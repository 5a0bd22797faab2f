"""``prreach-gcs serve`` stops within a few seconds of SIGTERM, even mid-assessment."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from prreach_gcs.link import MavlinkEndpoint, MissionClient, wait_for
from prreach_gcs.mission import load_mission
from prreach_gcs.service.convert import link_items_from_mission
from sim.harness import poll_until

ROOT = Path(__file__).resolve().parents[2]
MALL = ROOT / "missions" / "independence-mall-hop.waypoints"
MALL_HOME = "39.9505025,-75.1495915,12"


def test_sigterm_stops_serve_within_seconds_while_it_assesses(sims, tmp_path):
    sim = sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    out = tmp_path / "serve.out"
    with open(out, "wb") as log:
        serve = subprocess.Popen(
            [sys.executable, "-m", "prreach_gcs.cli", "serve", "--mavlink",
             f"udpin:127.0.0.1:{sim.ports['gcs_client']}", "--db", str(tmp_path / "s.db"),
             "--duration", "300"],
            stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
        )  # fmt: skip
    try:
        operator = MavlinkEndpoint(
            sim.ports["api_client"], ("127.0.0.1", sim.ports["api_vehicle"]), sysid=250, compid=190
        )
        with operator:
            assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
            items = link_items_from_mission(load_mission(MALL))
            MissionClient(operator, 1 + sim.instance).upload(items)
        # The assessment (with its PRR-offline solves) takes seconds to a minute from here.
        poll_until(lambda: "mission_changed" in out.read_text(), 60.0, "the mission assessed")
        started = time.monotonic()
        serve.send_signal(signal.SIGTERM)
        code = serve.wait(30.0)
        elapsed = time.monotonic() - started
        assert elapsed < 6.0, f"SIGTERM took {elapsed:.1f} s\n{out.read_text()[-2000:]}"
        assert code == 0
    finally:
        if serve.poll() is None:
            serve.kill()
            serve.wait()

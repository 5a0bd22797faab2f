"""``prreach-gcs serve`` stops within a few seconds of SIGTERM, even mid-assessment; killed
with SIGKILL mid-assessment, it leaves no process behind (worker pool, fork server, resource
tracker) within a few seconds."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from prreach_gcs.link import MavlinkEndpoint, MissionClient, wait_for
from prreach_gcs.mission import load_mission
from prreach_gcs.service.convert import link_items_from_mission
from sim.harness import die_with_parent, kill_group, poll_until

ROOT = Path(__file__).resolve().parents[2]
MALL = ROOT / "missions" / "independence-mall-hop.waypoints"
MALL_HOME = "39.9505025,-75.1495915,12"


def serve_assessing(sims, tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """A ``serve`` (in a session of its own) assessing the mission just uploaded to a sim,
    and the file of its output."""
    sim = sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    out = tmp_path / "serve.out"
    with open(out, "wb") as log:
        serve = subprocess.Popen(
            [sys.executable, "-m", "prreach_gcs.cli", "serve", "--mavlink",
             f"udpin:127.0.0.1:{sim.ports['gcs_client']}", "--db", str(tmp_path / "s.db"),
             "--duration", "300"],
            stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True,
            preexec_fn=die_with_parent,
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
    except BaseException:
        kill_group(serve)
        raise
    return serve, out


def session_processes(session_id: int) -> list[str]:
    """``pid command`` of every process left in session ``session_id``."""
    listed = subprocess.run(["ps", "-o", "pid=,args=", "-s", str(session_id)],
                            capture_output=True, text=True, check=False)  # fmt: skip
    return [line.strip() for line in listed.stdout.splitlines() if line.strip()]


def test_sigterm_stops_serve_within_seconds_while_it_assesses(sims, tmp_path):
    serve, out = serve_assessing(sims, tmp_path)
    try:
        started = time.monotonic()
        serve.send_signal(signal.SIGTERM)
        code = serve.wait(30.0)
        elapsed = time.monotonic() - started
        assert elapsed < 6.0, f"SIGTERM took {elapsed:.1f} s\n{out.read_text()[-2000:]}"
        assert code == 0
    finally:
        if serve.poll() is None:
            kill_group(serve)


def test_serve_killed_mid_assessment_leaves_no_process_behind(sims, tmp_path):
    serve, _ = serve_assessing(sims, tmp_path)
    try:
        assert len(session_processes(serve.pid)) > 2, "no worker pool to leave behind"
        serve.kill()  # SIGKILL to the service alone, as the OOM killer sends it
        serve.wait(10.0)
        poll_until(lambda: not session_processes(serve.pid), 5.0, "no process left",
                   interval_s=0.2)  # fmt: skip
    except TimeoutError:
        raise AssertionError(f"left behind: {session_processes(serve.pid)}") from None
    finally:
        if session_processes(serve.pid):
            kill_group(serve)

"""The harness hands out simulators only once they are bound, and says why one never was."""

from __future__ import annotations

import errno
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim.harness import poll_until, run_in_group


def test_a_started_simulator_has_bound_its_ports(sims) -> None:
    sim = sims.start(speed=5.0)
    for port in (sim.ports["gcs_vehicle"], sim.ports["api_vehicle"]):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            with pytest.raises(OSError) as taken:
                probe.bind(("0.0.0.0", port))
            assert taken.value.errno == errno.EADDRINUSE


def test_a_simulator_that_exits_before_binding_fails_with_its_log(sims, tmp_path) -> None:
    missing = tmp_path / "no-such.key"
    with pytest.raises(RuntimeError, match=r"exited \(2\) before binding its ports") as failed:
        sims.start(extra_args=("--signing-key", str(missing)))
    assert "no-such.key" in str(failed.value)  # the simulator's own error, from its log


# A child that starts a grandchild writing its pid to argv[1], then waits on it.
PARENT = (
    "import subprocess, sys; subprocess.Popen([sys.executable, '-c', "
    "'import os, sys, time; open(sys.argv[1], \"w\").write(str(os.getpid())); time.sleep(120)', "
    "sys.argv[1]]{preexec}).wait()"
)


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead and not yet reaped by init, does not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _grandchild(pid_file) -> int:
    return int(poll_until(lambda: pid_file.exists() and pid_file.read_text(), 60, "the pid"))


def test_a_command_that_times_out_leaves_no_grandchild(tmp_path) -> None:
    pid_file = tmp_path / "grandchild.pid"
    command = [sys.executable, "-c", PARENT.format(preexec=""), str(pid_file)]
    started = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired):
        run_in_group(command, timeout_s=5.0)
    assert time.monotonic() - started < 30
    pid = _grandchild(pid_file)
    poll_until(lambda: not _alive(pid), 5.0, f"grandchild {pid} to be gone")


def test_a_child_that_dies_with_its_parent_does(tmp_path) -> None:
    pid_file = tmp_path / "child.pid"
    preexec = ", preexec_fn=__import__('sim.harness').harness.die_with_parent"
    parent = subprocess.Popen([sys.executable, "-c", PARENT.format(preexec=preexec), str(pid_file)])
    try:
        pid = _grandchild(pid_file)
        assert _alive(pid)
    finally:
        parent.kill()  # SIGKILL: nothing of the parent's runs
        parent.wait()
    poll_until(lambda: not _alive(pid), 5.0, f"child {pid} to die with its parent")

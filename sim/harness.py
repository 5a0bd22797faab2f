"""Run simulators as subprocesses on free SITL instances (for tests, benchmarks, demos).

Parallel test runs on one machine must never share UDP ports.  :func:`claim_instance` takes an
instance number whose four ports (GCS 18570 + i / 14550 + i, API 14580 + i / 14540 + i) are
free, and holds an exclusive lock file for it so that cooperating processes skip it.
Instances are drawn from blocks of ten spaced fifty apart: PX4's port scheme makes instances
``i`` and ``i + 10`` (or ``+ 30``, ``+ 40``) share a port, which never happens inside a block.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TypeVar

__all__ = [
    "READY_TEXT",
    "READY_TIMEOUT_S",
    "InstanceClaim",
    "SimPool",
    "SimProcess",
    "claim_instance",
    "die_with_parent",
    "instance_ports",
    "kill_group",
    "poll_until",
    "run_in_group",
    "running_sim",
]

T = TypeVar("T")


def poll_until(
    condition: Callable[[], T | None], timeout_s: float, what: str, *, interval_s: float = 0.05
) -> T:
    """The first truthy value of ``condition()``, asked every ``interval_s`` (at least once,
    and once more at the deadline); :class:`TimeoutError` naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(interval_s)


# Part of the line sim.runner logs once both links are bound: a client that waits for it first
# never mistakes a slow start (python, numpy and pymavlink take 20 s and more to import on a
# machine at load 14) for a simulator that says nothing.
READY_TEXT = "GCS udp"
READY_TIMEOUT_S = 180.0

_LOCK_DIR = Path(tempfile.gettempdir()) / "prreach-sim-instances"
_CANDIDATES = [base + k for base in range(100, 560, 50) for k in range(10)]


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent() -> None:
    """A ``preexec_fn``: the child is sent SIGKILL when the process that started it dies
    (Linux's ``PR_SET_PDEATHSIG``), so a test run killed outright, whose teardown never runs,
    leaves no server behind."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG)")


def kill_group(process: subprocess.Popen) -> None:
    """SIGKILL to the process group ``process`` leads (started with ``start_new_session``):
    it and every child and grandchild still in it; then reap it."""
    with contextlib.suppress(ProcessLookupError):  # none of them is left
        os.killpg(process.pid, signal.SIGKILL)
    process.wait()


def run_in_group(
    command: list[str], *, timeout_s: float, **options: object
) -> subprocess.CompletedProcess[str]:
    """``subprocess.run(command, capture_output=True, text=True)`` in a session of its own,
    dying with this process, whose whole group is killed when it ends, times out
    (:class:`subprocess.TimeoutExpired`) or the caller is interrupted: unlike
    ``subprocess.run``, which kills the child alone, it leaves no worker process behind."""
    with subprocess.Popen(  # type: ignore[call-overload]
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, preexec_fn=die_with_parent, **options,
    ) as process:  # fmt: skip
        try:
            stdout, stderr = process.communicate(timeout=timeout_s)
        finally:
            kill_group(process)
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)


def instance_ports(instance: int) -> dict[str, int]:
    """The UDP ports PX4 SITL instance ``instance`` uses."""
    return {
        "gcs_vehicle": 18570 + instance,
        "gcs_client": 14550 + instance,
        "api_vehicle": 14580 + instance,
        "api_client": 14540 + instance,
    }


def _ports_free(instance: int) -> bool:
    for port in instance_ports(instance).values():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            try:
                sock.bind(("0.0.0.0", port))
            except OSError:
                return False
    return True


@dataclass
class InstanceClaim:
    """A held instance number; release it with :meth:`release`."""

    instance: int
    _lock: IO[bytes]

    def release(self) -> None:
        self._lock.close()


def claim_instance() -> InstanceClaim:
    """Lock and return a free instance (RuntimeError if none is free)."""
    _LOCK_DIR.mkdir(exist_ok=True)
    for instance in _CANDIDATES:
        lock = open(_LOCK_DIR / f"{instance}.lock", "wb")  # noqa: SIM115  held until release
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        if _ports_free(instance):
            return InstanceClaim(instance, lock)
        lock.close()
    raise RuntimeError("no free simulator instance (all candidate ports busy)")


class SimProcess:
    """``python -m sim`` on a claimed instance, logging to ``log_path``.

    Use as a context manager; leaving it sends SIGTERM (then SIGKILL after ``grace_s``).
    """

    def __init__(
        self,
        instance: int,
        *,
        speed: float = 1.0,
        seed: int = 0,
        log_path: Path,
        extra_args: tuple[str, ...] = (),
    ) -> None:
        self.instance = instance
        self.ports = instance_ports(instance)
        self.log_path = log_path
        self._args = [
            sys.executable,
            "-m",
            "sim",
            "--instance",
            str(instance),
            "--speed",
            str(speed),
            "--seed",
            str(seed),
            *extra_args,
        ]
        self.process: subprocess.Popen[bytes] | None = None
        self.returncode: int | None = None

    def start(self) -> SimProcess:
        root = Path(__file__).resolve().parent.parent
        env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
        with open(self.log_path, "wb") as log:
            self.process = subprocess.Popen(
                self._args, stdout=log, stderr=subprocess.STDOUT, env=env
            )
        return self

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> SimProcess:
        """Return once the simulator has bound its ports; :class:`RuntimeError` with its log if
        it exited first, :class:`TimeoutError` with its log after ``timeout_s``."""
        try:
            poll_until(
                lambda: READY_TEXT in self.log_text() or not self.alive(),
                timeout_s,
                f"simulator instance {self.instance} to bind its ports",
                interval_s=0.02,
            )
        except TimeoutError as timeout:
            raise TimeoutError(f"{timeout}; its log:\n{self.log_text()[-3000:]}") from None
        if READY_TEXT not in self.log_text():  # then it has exited
            code = None if self.process is None else self.process.returncode
            raise RuntimeError(
                f"simulator instance {self.instance} exited ({code}) before binding its ports; "
                f"its log:\n{self.log_text()[-3000:]}"
            )
        return self

    def stop(self, grace_s: float = 5.0) -> int:
        """SIGTERM, wait, SIGKILL if needed; returns the exit code."""
        if self.process is None:
            return 0
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(grace_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.returncode = self.process.returncode
        return self.returncode

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace")

    def __enter__(self) -> SimProcess:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()


@contextlib.contextmanager
def running_sim(
    log_dir: Path, *, speed: float = 1.0, seed: int = 0, extra_args: tuple[str, ...] = ()
) -> Iterator[SimProcess]:
    """Claim an instance, run a simulator on it until it has bound its ports; release both on
    exit."""
    claim = claim_instance()
    try:
        log_path = log_dir / f"sim-{claim.instance}.log"
        sim = SimProcess(
            claim.instance, speed=speed, seed=seed, log_path=log_path, extra_args=extra_args
        )
        with sim:
            yield sim.wait_ready()
    finally:
        claim.release()


class SimPool:
    """Simulators started on demand (each returned once it has bound its ports) and all stopped
    by :meth:`close` (a test fixture's body); ``base_args`` go to every one (e.g. the hazard
    model of the service it flies for)."""

    def __init__(self, log_dir: Path, base_args: tuple[str, ...] = ()) -> None:
        self.log_dir = log_dir
        self.base_args = base_args
        self._running: list[tuple[SimProcess, InstanceClaim]] = []

    def start(
        self, *, speed: float = 20.0, seed: int = 1, extra_args: tuple[str, ...] = ()
    ) -> SimProcess:
        claim = claim_instance()
        sim = SimProcess(
            claim.instance,
            speed=speed,
            seed=seed,
            log_path=self.log_dir / f"sim-{claim.instance}.log",
            extra_args=(*self.base_args, *extra_args),
        )
        self._running.append((sim.start(), claim))  # close() stops it even if it never binds
        return sim.wait_ready()

    def close(self) -> None:
        for sim, claim in self._running:
            sim.stop()
            claim.release()
        self._running.clear()

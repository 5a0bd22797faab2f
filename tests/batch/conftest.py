"""A real Dask cluster on 127.0.0.1: ``dask scheduler`` and two ``dask worker`` processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from sim.harness import poll_until


def _dask(*args: str) -> list[str]:
    # The `dask` console script of this interpreter's environment.
    return [str(Path(sys.executable).with_name("dask")), *args]


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture(scope="session")
def dask_scheduler(tmp_path_factory) -> Iterator[str]:
    """The address (``tcp://127.0.0.1:PORT``) of a scheduler with two one-thread workers."""
    directory = tmp_path_factory.mktemp("dask")
    scheduler_file = directory / "scheduler.json"
    env = dict(os.environ)
    logs = [open(directory / f"{name}.log", "wb") for name in ("scheduler", "w1", "w2")]  # noqa: SIM115
    processes = [
        subprocess.Popen(
            _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                  "--scheduler-file", str(scheduler_file)),
            stdout=logs[0], stderr=subprocess.STDOUT, env=env,
        )
    ]  # fmt: skip
    try:
        poll_until(scheduler_file.exists, 60, "the Dask scheduler's file")
        address = poll_until(
            lambda: json.loads(scheduler_file.read_text() or "{}").get("address"),
            30,
            "the scheduler's address",
        )
        for index, log in enumerate(logs[1:], start=1):
            processes.append(
                subprocess.Popen(
                    _dask("worker", address, "--nthreads", "1", "--no-dashboard",
                          "--name", f"w{index}", "--local-directory", str(directory)),
                    stdout=log, stderr=subprocess.STDOUT, env=env,
                )
            )  # fmt: skip
        from dask.distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for process in reversed(processes):
            _stop(process)
        for log in logs:
            log.close()

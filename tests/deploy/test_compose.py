"""``docker-compose.yml`` cannot rot: it validates against the compose-spec schema, and each
service's command line (and health check) runs here, on the machine's PostgreSQL, with the
file's own environment-variable defaults overridden only where the host differs from a
container (addresses, ports, the database's user and name).

``scripts/compose-smoke`` runs the real stack in Docker; this test needs no Docker.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest
import sqlalchemy
import yaml
from dask.distributed import Client

from prreach_gcs.store import EventKind, create_store
from prreach_gcs.store.migrate import current_revision, head_revision
from sim.harness import claim_instance, poll_until

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker-compose.yml"
BIN = Path(sys.executable).parent  # the environment's prreach-gcs and dask scripts
VARIABLE = re.compile(r"\$\{(\w+)(?:(:?[-?])([^}]*))?\}")


def interpolate(value: object, env: Mapping[str, str]) -> object:
    """Compose's ``${VAR}``, ``${VAR:-default}``, ``${VAR-default}``, ``${VAR:?error}``."""
    if isinstance(value, dict):
        return {key: interpolate(item, env) for key, item in value.items()}
    if isinstance(value, list):
        return [interpolate(item, env) for item in value]
    if not isinstance(value, str):
        return value

    def substitute(match: re.Match[str]) -> str:
        name, operator, argument = match.groups()
        present = name in env and (env[name] != "" or not (operator or "").startswith(":"))
        if present:
            return env[name]
        if operator and operator.endswith("?"):
            raise KeyError(f"{name}: {argument}")
        return argument or ""

    return VARIABLE.sub(substitute, value)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_the_compose_file_validates_against_the_compose_spec():
    checker = BIN / "check-jsonschema"
    result = subprocess.run(
        [str(checker), "--builtin-schema", "vendor.compose-spec", str(COMPOSE)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_setting_is_documented():
    names = set(VARIABLE.findall(COMPOSE.read_text()))
    documented = (ROOT / "docs" / "deployment.md").read_text()
    missing = sorted({name for name, _, _ in names} - set(re.findall(r"`(\w+)`", documented)))
    assert missing == []


def test_a_missing_password_stops_compose_with_a_message():
    spec = yaml.safe_load(COMPOSE.read_text())
    with pytest.raises(KeyError, match="POSTGRES_PASSWORD"):
        interpolate(spec["services"]["gcs"]["environment"], {})


class Stack:
    """The compose services' command lines as processes on this machine."""

    def __init__(self, env: dict[str, str], logs: Path) -> None:
        spec = yaml.safe_load(COMPOSE.read_text())
        self.services = interpolate(spec["services"], env)
        self.env = {**os.environ, **env, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
        self.logs = logs
        self.processes: list[subprocess.Popen] = []

    def start(self, service: str) -> subprocess.Popen:
        spec = self.services[service]
        environment = {**self.env, **{k: str(v) for k, v in spec.get("environment", {}).items()}}
        log = (self.logs / f"{service}.log").open("wb")
        process = subprocess.Popen(
            spec["command"], env=environment, stdout=log, stderr=subprocess.STDOUT
        )
        log.close()
        self.processes.append(process)
        return process

    def healthy(self, service: str) -> bool:
        test = self.services[service]["healthcheck"]["test"]
        assert test[0] == "CMD"
        result = subprocess.run(
            test[1:], env=self.env, capture_output=True, timeout=30, check=False
        )
        return result.returncode == 0

    def log(self, service: str) -> str:
        return (self.logs / f"{service}.log").read_text(errors="replace")[-3000:]

    def stop(self) -> None:
        for process in reversed(self.processes):
            if process.poll() is None:
                process.terminate()
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


@pytest.fixture
def stack(postgres_database, tmp_path) -> Iterator[tuple[Stack, str]]:
    url = sqlalchemy.engine.make_url(postgres_database)
    claim = claim_instance()  # the sim's ports, held from every other test's sims
    env = {
        "POSTGRES_PASSWORD": "unused-with-trust-auth",
        "PRREACH_DB_HOST": url.host,
        "PRREACH_DB_PORT": str(url.port),
        "PRREACH_DB_USER": url.username,
        "PRREACH_DB_NAME": url.database,
        "PRREACH_HTTP_PORT": str(free_port()),
        "PRREACH_SIM_INSTANCE": str(claim.instance),
        "PRREACH_MAVLINK_PORT": str(14550 + claim.instance),
        "PRREACH_DASK_HOST": "127.0.0.1",
        "PRREACH_DASK_PORT": str(free_port()),
        "PRREACH_DASK_DASHBOARD_PORT": str(free_port()),
        "PRREACH_CACHE_DIR": str(tmp_path / "cache"),
    }
    stack = Stack(env, tmp_path)
    try:
        yield stack, postgres_database
    finally:
        stack.stop()
        claim.release()


@pytest.mark.postgres
def test_each_service_command_runs_against_postgresql(stack, tmp_path):
    stack, url = stack
    if stack.services["db"]["healthcheck"]["test"][1] == "pg_isready":
        assert stack.healthy("db"), "pg_isready with the db service's arguments failed"

    gcs = stack.start("gcs")
    poll_until(lambda: gcs.poll() is not None or stack.healthy("gcs"), 120, "gcs's /healthz")
    assert gcs.poll() is None, stack.log("gcs")
    store = create_store(url)  # migrated by serve already
    try:
        assert current_revision(store.engine) == head_revision()

        stack.start("sim")  # wired to gcs: its vehicle shows up in the database
        poll_until(lambda: store.events(kinds=[EventKind.CONNECTED]), 60,
                   f"the sim's vehicle\n{stack.log('gcs')}\n{stack.log('sim')}")  # fmt: skip

        stack.start("scheduler")
        stack.start("worker")
        address = f"tcp://127.0.0.1:{stack.env['PRREACH_DASK_PORT']}"
        poll_until(lambda: _workers(address), 90, f"a Dask worker\n{stack.log('worker')}")
        out = tmp_path / "batch"
        mission = str(ROOT / "missions" / "center_city_east_short_hop.plan")
        batch = subprocess.run(
            [str(BIN / "prreach-gcs"), "assess-batch", mission, "--no-gains", "--out", str(out),
             "--scheduler", address, "--db", url],
            capture_output=True, text=True, timeout=300, check=False,
        )  # fmt: skip
        assert batch.returncode == 0, batch.stderr
        (entry,) = json.loads((out / "summary.json").read_text())
        assert entry["error"] is None and entry["verdict"] in ("accept", "reject")
        assert [item.risk for item in store.batch(1).items] == [entry["risk"]]
    finally:
        store.dispose()


def _workers(address: str) -> int:
    try:
        with Client(address, timeout="5s") as client:
            return len(client.scheduler_info()["workers"])
    except OSError:
        return 0

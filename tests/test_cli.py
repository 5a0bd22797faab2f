"""The command line loads only what the command it runs needs."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("numpy", "scipy", "control", "shapely", "pyproj", "pymavlink", "sqlalchemy", "matplotlib")

PROBE = """
import contextlib, io, json, sys
from prreach_gcs.cli import main
with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.suppress(SystemExit):
    main(sys.argv[1:])
print(json.dumps({"modules": sorted(sys.modules), "help": out.getvalue()}))
"""


def loaded(*argv: str) -> tuple[set[str], str]:
    """Module names imported (in a fresh interpreter) and the text printed by ``argv``."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, check=True
    )
    report = json.loads(done.stdout.splitlines()[-1])
    return set(report["modules"]), report["help"]


def heavy_in(modules: set[str]) -> list[str]:
    return sorted(
        m for m in modules if m.split(".")[0] in HEAVY or m.startswith("prreach_gcs.engine")
    )


def test_top_level_help_lists_every_command_and_imports_no_numerics():
    modules, text = loaded("--help")
    assert heavy_in(modules) == []
    assert not any(m.startswith("prreach_gcs.commands.") for m in modules)
    for command in ("solve", "sim", "assess", "serve", "demo", "reproduce"):
        assert command in text


@pytest.mark.parametrize("command", ["solve", "reproduce", "demo", "sim"])
def test_a_commands_help_imports_only_that_command(command):
    modules, text = loaded(command, "--help")
    assert heavy_in(modules) == []
    commands = {m for m in modules if m.startswith("prreach_gcs.commands.")}
    assert commands == {f"prreach_gcs.commands.{command}"}
    assert f"prreach-gcs {command}" in text

"""The ``prreach-gcs`` command line: one sub-command per module, imported only when it runs.

Each entry of :data:`COMMANDS` names a module exposing ``register(parser)``, which adds the
command's arguments to its parser and sets ``func`` (called with the parsed namespace,
returning the exit code).  :func:`main` imports the module of the command named on the command
line and no other, so ``prreach-gcs --help`` loads no numerics and a command's heavy
dependencies load only when it runs.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help shown by ``prreach-gcs --help``)
COMMANDS: dict[str, tuple[str, str]] = {
    "solve": (
        "prreach_gcs.commands.solve",
        "one risk-bounded gain solve (PRR-offline or PRR-online) on a CONOPS",
    ),
    "sim": ("prreach_gcs.commands.sim", "run a PX4-style SITL simulator"),
    "assess": (
        "prreach_gcs.commands.assess",
        "pre-flight risk assessment of a mission (.plan or QGC WPL 110)",
    ),
    "assess-batch": (
        "prreach_gcs.commands.assess_batch",
        "assess many missions as Dask tasks (summary.json and the database)",
    ),
    "serve": (
        "prreach_gcs.commands.serve",
        "run the ground risk service (assessment, arm gate, hazard response)",
    ),
    "db": ("prreach_gcs.commands.db", "database maintenance (migrations)"),
    "token": ("prreach_gcs.commands.token", "create, list and revoke REST API tokens"),
    "demo": (
        "prreach_gcs.commands.demo",
        "fly a sample mission in the simulator with a hazard injected mid-flight",
    ),
    "reproduce": (
        "prreach_gcs.commands.reproduce",
        "reproduce the paper's Tables I-III and Figures 1-2 (paper grids, Philadelphia)",
    ),
}


def build_parser(commands: tuple[str, ...] | None = None) -> argparse.ArgumentParser:
    """The parser with the arguments of ``commands`` (default: all); the others are listed
    with their help line only, their modules not imported."""
    parser = argparse.ArgumentParser(
        prog="prreach-gcs",
        description="MAVLink ground-station risk service built on PRReach.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, summary) in COMMANDS.items():
        sub = subparsers.add_parser(name, help=summary, description=summary)
        if commands is None or name in commands:
            importlib.import_module(module_name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    named = tuple(arg for arg in argv[:1] if arg in COMMANDS)  # the sub-command comes first
    args = build_parser(named).parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())

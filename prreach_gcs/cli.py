"""The ``prreach-gcs`` command line: one sub-command per module, imported lazily.

Each entry of :data:`COMMANDS` names a module exposing ``register(subparsers)``, which adds its
parser and sets ``func`` (called with the parsed namespace, returning the exit code).  Lazy
imports keep ``prreach-gcs --help`` quick and let a command's heavy dependencies load only
when it runs.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS: tuple[str, ...] = (
    "prreach_gcs.commands.solve",
    "prreach_gcs.commands.sim",
    "prreach_gcs.commands.assess",
    "prreach_gcs.commands.serve",
    "prreach_gcs.commands.token",
    "prreach_gcs.commands.demo",
    "prreach_gcs.commands.reproduce",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prreach-gcs",
        description="MAVLink ground-station risk service built on PRReach.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMANDS:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())

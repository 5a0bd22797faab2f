"""``prreach-gcs sim``: run the PX4-style SITL simulator (see ``docs/sim.md``)."""

from __future__ import annotations

import argparse


def register(parser: argparse.ArgumentParser) -> None:
    from sim.options import add_arguments

    parser.description = "PX4-style SITL simulator of the linearised quadrotor (PX4 SITL ports)."
    add_arguments(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from sim.runner import run

    return run(args)

"""Command-line options of the simulator (light: no numpy or pymavlink at import)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from prreach_gcs.domain import DEFAULT_HAZARD_MODEL, HAZARD_MODELS

__all__ = ["DEFAULT_HOME", "add_arguments"]

DEFAULT_HOME = (39.9526, -75.1652, 12.0)  # Philadelphia City Hall, Center City
MAX_INSTANCE = 254


def _home(text: str) -> tuple[float, float, float]:
    parts = [float(p) for p in text.split(",")]
    if len(parts) != 3 or not all(math.isfinite(p) for p in parts):
        raise argparse.ArgumentTypeError(f"expected LAT,LON,ALT, got {text!r}")
    return parts[0], parts[1], parts[2]


def _speed(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"speed must be > 0 (or 'inf'), got {text!r}")
    return value


def _instance(text: str) -> int:
    value = int(text)
    if not 0 <= value <= MAX_INSTANCE:  # system id 1 + i is at most 255
        raise argparse.ArgumentTypeError(f"instance must be 0..{MAX_INSTANCE}, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The simulator's command-line options (shared by ``python -m sim`` and the CLI)."""
    parser.add_argument(
        "--instance", type=_instance, default=0, help="SITL instance i (ports + i, sysid 1 + i)"
    )
    parser.add_argument(
        "--home",
        type=_home,
        default=DEFAULT_HOME,
        metavar="LAT,LON,ALT",
        help="home position (default: Philadelphia Center City)",
    )
    parser.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="FACTOR",
        help="simulated seconds per wall second ('inf': as fast as possible)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the gust generator")
    parser.add_argument("--gust-steps", type=int, default=10, help="model steps a gust is held")
    parser.add_argument(
        "--hazard-model",
        choices=HAZARD_MODELS,
        default=DEFAULT_HAZARD_MODEL,
        help="what each cause does: 'uniform' (the paper's) or 'city' (rotors saturate, the "
        "deficient rotor gives 60 %%, Dryden gusts); the service assesses and flies the same "
        f"(default {DEFAULT_HAZARD_MODEL})",
    )
    parser.add_argument(
        "--signing-key",
        type=Path,
        default=None,
        metavar="FILE",
        help="file with a 32-byte MAVLink 2 key (binary or 64 hex digits) to sign the GCS link",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=math.inf,
        metavar="SECONDS",
        help="stop after this much simulated time",
    )
    parser.add_argument("--log-level", default="INFO", help="logging level (default INFO)")

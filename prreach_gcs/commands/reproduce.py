"""``prreach-gcs reproduce``: the paper's experiments on its grids and on Philadelphia.

Writes ``DIR/results.json``, ``DIR/tables.md`` (the paper's Tables I-III, ours beside the
paper's) and ``DIR/fig1_<map>.png`` / ``DIR/fig2_<map>.png`` (the paper's Figures 1 and 2).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

MAPS = ("paper", "philadelphia")


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (__doc__ or "").splitlines()[0]
    parser.add_argument(
        "--out", type=Path, default=Path("reproduction"), help="output directory (reproduction)"
    )
    parser.add_argument("--trials", type=int, default=100, help="experiment-2 flights (100)")
    parser.add_argument("--map", choices=[*MAPS, "all"], default="all", help="maps (all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trial draws")
    parser.add_argument("--degree", type=int, default=3, help="surrogate degree (3, the paper's)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prreach_gcs.commands.paths import check_output_dir
    from prreach_gcs.engine.errors import EngineError
    from prreach_gcs.report.reproduction import write_reproduction

    names = MAPS if args.map == "all" else (args.map,)
    try:
        check_output_dir(args.out, "--out")
        write_reproduction(
            args.out,
            names,
            trials=args.trials,
            seed=args.seed,
            degree=args.degree,
            workers=args.workers,
        )
    except (EngineError, ValueError) as error:  # map-data and argument errors are ValueErrors
        print(f"prreach-gcs reproduce: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {args.out / 'results.json'}, tables.md and figures")
    return 0

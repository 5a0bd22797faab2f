"""``prreach-gcs solve``: one risk-bounded gain solve on a CONOPS, as self-contained JSON."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from prreach_gcs.domain import HAZARD_CAUSES, OUTCOMES, Outcome


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Solve for risk-bounded gains on the paper's CONOPS (a 2 x 2 initial box centred at "
        "(5.5, 6), target at the origin) and print or write a self-contained JSON result."
    )
    parser.add_argument(
        "--cause",
        choices=[c.value for c in HAZARD_CAUSES],
        default="rotor",
        help="hazard cause (default: rotor)",
    )
    parser.add_argument(
        "--outcome",
        choices=[o.value for o in OUTCOMES],
        default=Outcome.PERSON.value,
        help="hazard outcome map (default: person)",
    )
    parser.add_argument(
        "--conops",
        choices=["paper", "philadelphia"],
        default="paper",
        help="'paper' (default: its 2 x 2 box to the origin, on --map) or 'philadelphia' (the "
        "reproduction's Center City CONOPS in metres, on the real maps, with its city-scale "
        "LQR weights, 2.4 s risk period and loss-of-control weighting)",
    )
    parser.add_argument(
        "--map",
        default="paper",
        help="map for the paper's CONOPS: 'paper' (default: the paper's grids, embedded, or from "
        "$PRREACH_DATA_DIR when set), 'default', 'philadelphia', or a .npz map bundle",
    )
    parser.add_argument(
        "--online-from",
        type=int,
        default=None,
        metavar="K",
        help="solve PRR-online from risk step K (nominal flight until then)",
    )
    parser.add_argument(
        "--form",
        choices=["k", "paper"],
        default="k",
        help="optimise K (48 unknowns, default) or the paper's D (144)",
    )
    parser.add_argument("--horizon", type=int, help="risk steps T (default: the scenario's)")
    parser.add_argument(
        "--period-steps",
        type=int,
        help="100 Hz model steps per risk step (default: the scenario's)",
    )
    parser.add_argument("--degree", type=int, default=3, help="surrogate polynomial degree")
    parser.add_argument("--json", metavar="PATH", help="write the result as JSON ('-' = stdout)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prreach_gcs.engine.errors import EngineError
    from prreach_gcs.experiments.solve import SolveRequest, run_solve, summary

    options = {k: v for k, v in vars(args).items() if k not in ("command", "func", "json")}
    try:
        outcome = run_solve(SolveRequest(**options))
    except (EngineError, ValueError, OSError) as error:
        print(f"prreach-gcs solve: error: {error}", file=sys.stderr)
        return 2
    print(summary(outcome.document, outcome.solution),
          file=sys.stderr if args.json == "-" else sys.stdout)  # fmt: skip
    if args.json:
        text = json.dumps(outcome.document, indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0 if outcome.solution.verified else 1

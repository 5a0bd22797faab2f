"""``prreach-gcs reproduce``: the paper's experiments on its grids and on Philadelphia.

Writes ``DIR/results.json``, ``DIR/tables.md`` (the paper's Tables I-III, ours beside the
paper's) and ``DIR/fig1_<map>.png`` / ``DIR/fig2_<map>.png`` (the paper's Figures 1 and 2).
Experiment 2's online solves run in a process pool, one worker per core; each worker receives
the set-up once (pickled), so tasks carry only indices.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm import tqdm

from prreach_gcs.commands.paths import check_output_dir
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.errors import EngineError
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.reproduce import CAUSES, OUTCOMES, Prepared, cells_of, prepare, run_trial, scenario
from prreach_gcs.reproduce_report import (
    figure_offline,
    figure_online,
    results_json,
    tables_markdown,
)

MAPS = ("paper", "philadelphia")
_WORKER: dict[str, Prepared] = {}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Tables I-III and Figures 1-2 (paper grids, Philadelphia)",
        description=__doc__.splitlines()[0],
    )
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
    if args.trials < 1:
        print("prreach-gcs reproduce: error: --trials must be at least 1", file=sys.stderr)
        return 2
    names = MAPS if args.map == "all" else (args.map,)
    try:
        check_output_dir(args.out, "--out")
        results = {name: _reproduce(name, args) for name in names}
    except (EngineError, MapDataError, ValueError) as error:
        print(f"prreach-gcs reproduce: error: {error}", file=sys.stderr)
        return 2
    (args.out / "results.json").write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    (args.out / "tables.md").write_text(tables_markdown(results), encoding="utf-8")
    print(f"wrote {args.out / 'results.json'}, tables.md and figures")
    return 0


def _prepare(name: str, trials: int, seed: int, degree: int) -> Prepared:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # repairs of known invalid OSM / LI geometry
        return prepare(scenario(name, degree=degree), trials, seed)


def _init_worker(name: str, prep: Prepared) -> None:
    _WORKER[name] = prep


def _task(task: tuple[str, str, str, int]):
    name, cause, outcome, index = task
    return task, run_trial(
        _WORKER[name], next(c for c in CAUSES if c.value == cause), outcome, index
    )


def _reproduce(name: str, args: argparse.Namespace) -> dict:
    prep = _prepare(name, args.trials, args.seed, args.degree)
    tasks = [
        (name, cause.value, outcome, index)
        for outcome in OUTCOMES
        for cause in CAUSES
        for index in range(args.trials)
    ]
    trials: dict = {
        (cause, outcome): [None] * args.trials for cause in CAUSES for outcome in OUTCOMES
    }
    with ProcessPoolExecutor(
        max_workers=max(1, args.workers),
        initializer=_init_worker,
        initargs=(name, prep),
    ) as pool:
        done = pool.map(_task, tasks, chunksize=4)
        for (_, cause, outcome, index), outcome_of_trial in tqdm(
            done, total=len(tasks), desc=f"{name}: online flights", unit="solve"
        ):
            trials[Cause(cause), outcome][index] = outcome_of_trial
    args.out.mkdir(parents=True, exist_ok=True)
    figure_offline(prep, str(args.out / f"fig1_{name}.png"))
    figure_online(prep, str(args.out / f"fig2_{name}.png"))
    return results_json(prep, cells_of(prep, trials))

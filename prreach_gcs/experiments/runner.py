"""Run the reproduction on one map: experiment 1 in this process, experiment 2's online flights
in a process pool, one worker per core.  Each worker receives the set-up once (pickled), so
tasks carry only indices.
"""

from __future__ import annotations

import warnings
from concurrent.futures import ProcessPoolExecutor

from tqdm import tqdm

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.experiments.reproduce import (
    CAUSES,
    OUTCOMES,
    Cell,
    Prepared,
    TrialOutcome,
    cells_of,
    prepare,
    run_trial,
)
from prreach_gcs.scenarios.settings import scenario

__all__ = ["run_map"]

_WORKER: dict[str, Prepared] = {}


def run_map(
    name: str, *, trials: int, seed: int = 0, degree: int = 3, workers: int = 1
) -> tuple[Prepared, list[Cell]]:
    """Experiments 1 and 2 on scenario ``name`` with ``trials`` online flights per cell."""
    if trials < 1:
        raise ValueError("--trials must be at least 1")
    prep = _prepare(name, trials, seed, degree)
    tasks = [
        (name, cause.value, outcome, index)
        for outcome in OUTCOMES
        for cause in CAUSES
        for index in range(trials)
    ]
    flights: dict[tuple[Cause, str], list[TrialOutcome]] = {
        (cause, outcome): [] for cause in CAUSES for outcome in OUTCOMES
    }
    with ProcessPoolExecutor(
        max_workers=max(1, workers),
        initializer=_init_worker,
        initargs=(name, prep),
    ) as pool:
        done = pool.map(_task, tasks, chunksize=4)
        # map() yields in task order: each cell's flights arrive by index.
        for (_, cause, outcome, _index), flight in tqdm(
            done, total=len(tasks), desc=f"{name}: online flights", unit="solve"
        ):
            flights[Cause(cause), outcome].append(flight)
    return prep, cells_of(prep, flights)


def _prepare(name: str, trials: int, seed: int, degree: int) -> Prepared:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # repairs of known invalid OSM / LI geometry
        return prepare(scenario(name, degree=degree), trials, seed)


def _init_worker(name: str, prep: Prepared) -> None:
    _WORKER[name] = prep


def _task(task: tuple[str, str, str, int]) -> tuple[tuple[str, str, str, int], TrialOutcome]:
    name, cause, outcome, index = task
    return task, run_trial(_WORKER[name], Cause(cause), outcome, index)

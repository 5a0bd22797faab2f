"""The paper's experiments (Section V-C) on the paper's grids and on real Philadelphia maps.

Experiment 1 (Table I): for each hazard cause and outcome, PRR-offline against the cause's
LQR over the whole CONOPS: % risk reduction and % change in final distance to target.

Experiment 2 (Tables II and III): ``trials`` flights, each from an initial set centred at a
random point of ``X0`` (same size as ``X0``), flying the nominal LQR until the cause appears at
a random risk step ``k'``; from ``k'`` the cause's LQR, the PRR-offline gains and a PRR-online
solve from the current reach set are compared by risk-to-go over ``[k', T]`` and final
distance.  PRR-online is held to "no riskier than the fallback": its thresholds are
``min(r_k, p_k(K_offline))`` from the current set, so it never does worse than switching to the
offline gains, which is what the service would fly if the online solve failed or were late
(and what we count as flown when a solve is not verified).

Every solve goes through the engine's pipeline (:meth:`PrrCase.solve`): verified means on the
exact map, against thresholds computed on it; the surrogate's risks (all the paper has) are
reported beside the exact ones.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from prreach_gcs.domain import HAZARD_CAUSES as CAUSES
from prreach_gcs.domain import OUTCOMES
from prreach_gcs.engine.dynamics import Cause, lqr_gain
from prreach_gcs.engine.evaluation import Claim, GainEvaluation, evaluate_gain
from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.engine.pipeline import PrrCase, PrrResult, shared_fit_domain
from prreach_gcs.engine.problem import build_case, position_box
from prreach_gcs.engine.reach import Conops
from prreach_gcs.engine.surrogate import FitReport, PolynomialSurrogate
from prreach_gcs.maps import fit_cached
from prreach_gcs.scenarios.settings import Scenario

__all__ = [
    "CAUSES",
    "OUTCOMES",
    "Cell",
    "Prepared",
    "TrialOutcome",
    "cells_of",
    "flown_offline",
    "prepare",
    "run_trial",
]


# An online solve has a deadline: at most this many SLSQP iterations (7-20 ms each here), after
# which an unverified result falls back to the offline gains, as the service's response does.
ONLINE_MAX_ITERATIONS = 30


def cases(sc: Scenario, start_xy: np.ndarray | None = None) -> dict[Cause, PrrCase]:
    """One case per cause, from an initial square centred at ``start_xy`` (default: X0's)."""
    centre = np.asarray(sc.conops.start_xy if start_xy is None else start_xy, dtype=float)
    initial = position_box(centre, sc.conops.initial_half_width)
    out = {}
    for cause in CAUSES:
        case = build_case(
            cause,
            initial,
            np.asarray(sc.conops.target_xy),
            horizon=sc.horizon,
            period_steps=sc.period_steps,
        )
        out[cause] = replace(
            case,
            K_lqr=lqr_gain(case.model, sc.Q, sc.R),
            K_nominal=lqr_gain(case.nominal_model, sc.Q, sc.R),
            decay_rate_per_s=sc.decay_rate_per_s,
        )
    return out


def moved(sc: Scenario, base: dict[Cause, PrrCase], start_xy: np.ndarray) -> dict[Cause, PrrCase]:
    """The cases with the initial square moved to ``start_xy`` (gains do not depend on it)."""
    initial = position_box(np.asarray(start_xy, dtype=float), sc.conops.initial_half_width)
    target = np.asarray(sc.conops.target_xy, dtype=float)
    return {
        cause: replace(
            case,
            conops=Conops.regulation(
                initial, target, sc.horizon, sc.period_steps, case.conops.disturbance
            ),
        )
        for cause, case in base.items()
    }


@dataclass
class Cell:
    """Everything the experiments produce for one cause x outcome on one map."""

    cause: Cause
    outcome: str
    fit: FitReport
    offline: PrrResult
    trials: list[TrialOutcome]


@dataclass
class TrialOutcome:
    """One experiment-2 flight: risk-to-go and final distance from the onset per controller."""

    onset_step: int
    start_xy: np.ndarray
    lqr: GainEvaluation
    offline: GainEvaluation
    online: GainEvaluation
    online_verified: bool
    online_solve_time_s: float


def offline_solution(
    case: PrrCase, surrogate: PolynomialSurrogate, hazard_map: HazardMap
) -> PrrResult:
    return case.solve(hazard_map, surrogate=surrogate)


def flown_offline(solved: PrrResult) -> GainEvaluation:
    """What a product flies after an offline solve: its gains when they carry a claim on the
    exact map, otherwise the cause's LQR (the solve's reference), as the service does."""
    return solved.result if solved.claim is not Claim.NONE else solved.baseline


def online_trial(
    case: PrrCase,
    K_offline: np.ndarray,
    surrogate: PolynomialSurrogate,
    hazard_map: HazardMap,
    onset_step: int,
) -> TrialOutcome:
    """Fly nominal to ``onset_step``, then compare LQR, PRR-offline and PRR-online (held to
    no riskier than the offline set, on the exact map, at every step)."""
    rest = case.from_step(onset_step)
    lqr = evaluate_gain(rest.model, rest.conops, case.K_lqr, surrogate, hazard_map)
    offline = evaluate_gain(rest.model, rest.conops, K_offline, surrogate, hazard_map)
    solved = rest.solve(
        hazard_map,
        surrogate=surrogate,
        cap=offline.step_risk_exact,
        K_start=K_offline,
        K_current=K_offline,
        max_iterations=ONLINE_MAX_ITERATIONS,
    )
    return TrialOutcome(
        onset_step=onset_step,
        start_xy=case.conops.initial_set.center[:2] + case.conops.target_xy,
        lqr=lqr,
        offline=offline,
        online=solved.result if solved.verified else offline,
        online_verified=solved.verified,
        online_solve_time_s=solved.solve_time_s,
    )


def fit_domain(sc: Scenario) -> Bounds:
    """One domain for every cause: the map and every LQR footprint, with room to move."""
    xmin, xmax, ymin, ymax = shared_fit_domain(list(cases(sc).values()))
    mx0, mx1, my0, my1 = sc.named.extent
    return (min(xmin, mx0), max(xmax, mx1), min(ymin, my0), max(ymax, my1))


def trial_draws(sc: Scenario, trials: int, seed: int) -> list[tuple[np.ndarray, int]]:
    """Random initial-set centres in X0 and onset steps in ``1..T-1`` (reproducible)."""
    rng = np.random.default_rng(seed)
    half = sc.conops.initial_half_width
    draws = []
    for _ in range(trials):
        offset = rng.uniform(-half, half, size=2)
        draws.append((np.asarray(sc.conops.start_xy) + offset, int(rng.integers(1, sc.horizon))))
    return draws


@dataclass
class Prepared:
    """A scenario ready for experiment 2: surrogates, offline solutions and the trial draws."""

    scenario: Scenario
    domain: Bounds
    base_cases: dict[Cause, PrrCase]
    surrogates: dict[str, PolynomialSurrogate]
    fits: dict[str, FitReport]
    offline: dict[tuple[Cause, str], PrrResult]
    draws: list[tuple[np.ndarray, int]]
    trial_cases: list[dict[Cause, PrrCase]]


def prepare(sc: Scenario, trials: int, seed: int = 0) -> Prepared:
    """Experiment 1 and the set-up of experiment 2 (deterministic: workers redo it)."""
    domain = fit_domain(sc)
    base_cases = cases(sc)
    surrogates, fits, offline = {}, {}, {}
    for outcome in OUTCOMES:
        surrogates[outcome], fits[outcome] = fit_cached(
            sc.named.maps[outcome], degree=sc.degree, domain=domain
        )
        for cause in CAUSES:
            offline[cause, outcome] = offline_solution(
                base_cases[cause], surrogates[outcome], sc.named.maps[outcome]
            )
    draws = trial_draws(sc, trials, seed)
    trial_cases = [moved(sc, base_cases, start) for start, _ in draws]
    return Prepared(sc, domain, base_cases, surrogates, fits, offline, draws, trial_cases)


def run_trial(prep: Prepared, cause: Cause, outcome: str, index: int) -> TrialOutcome:
    """Experiment-2 flight ``index`` for one cause x outcome."""
    return online_trial(
        prep.trial_cases[index][cause],
        flown_offline(prep.offline[cause, outcome]).K,
        prep.surrogates[outcome],
        prep.scenario.named.maps[outcome],
        prep.draws[index][1],
    )


def cells_of(prep: Prepared, trials: dict[tuple[Cause, str], list[TrialOutcome]]) -> list[Cell]:
    return [
        Cell(
            cause, outcome, prep.fits[outcome], prep.offline[cause, outcome], trials[cause, outcome]
        )
        for outcome in OUTCOMES
        for cause in CAUSES
    ]

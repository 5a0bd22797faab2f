"""One risk-bounded gain solve on a scenario, as a self-contained, re-verifiable JSON document.

``prreach-gcs solve`` runs one: the paper's CONOPS on a chosen map, or the reproduction's
Philadelphia scenario.  The document carries the model, sets, map, surrogate and gains, so that
a reader can re-check every step risk without this code.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from prreach_gcs import __version__
from prreach_gcs.domain import HAZARD_CAUSES, Cause
from prreach_gcs.engine.dynamics import LQR_Q, LQR_R, PAPER_WIND, WindModel
from prreach_gcs.engine.hazard import Bounds, GridMap, HazardMap
from prreach_gcs.engine.pipeline import PrrCase, PrrResult, shared_fit_domain
from prreach_gcs.engine.problem import (
    PAPER_HORIZON,
    PAPER_PERIOD_STEPS,
    build_case,
    position_box,
)
from prreach_gcs.engine.surrogate import FitReport, PolynomialSurrogate
from prreach_gcs.experiments import reproduce
from prreach_gcs.maps.cache import fit_cached
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.registry import load_map
from prreach_gcs.scenarios import PAPER_CONOPS
from prreach_gcs.scenarios.settings import scenario

__all__ = ["SolveOutcome", "SolveRequest", "run_solve", "summary"]


@dataclass(frozen=True)
class SolveRequest:
    """What to solve (the ``solve`` command's options)."""

    cause: str = "rotor"
    outcome: str = "person"
    conops: Literal["paper", "philadelphia"] = "paper"
    map: str = "paper"
    online_from: int | None = None
    form: Literal["k", "paper"] = "k"
    horizon: int | None = None
    period_steps: int | None = None
    degree: int = 3


@dataclass(frozen=True)
class SolveOutcome:
    """The solution and its JSON document."""

    solution: PrrResult
    document: dict


def run_solve(args: SolveRequest) -> SolveOutcome:
    """Build the scenario's problem, fit the surrogate, solve and describe the result."""
    problem = _paper_problem(args) if args.conops == "paper" else _city_problem(args)
    case = problem.cases[Cause(args.cause)]
    # One fit domain for every cause, so that all causes are scored by the same surrogate.
    surrogate, fit = fit_cached(problem.hazard_map, degree=args.degree, domain=problem.domain)
    solution = _solve(case, surrogate, problem.hazard_map, args)
    return SolveOutcome(solution, _result_json(case, solution, surrogate, fit, problem, args))


@dataclass(frozen=True)
class _Problem:
    """What a solve runs on: one case per cause, the outcome's map and the fit domain."""

    cases: dict[Cause, PrrCase]
    hazard_map: HazardMap
    map_info: dict
    domain: Bounds
    Q: np.ndarray
    R: np.ndarray


def _paper_problem(args: SolveRequest) -> _Problem:
    hazard_map, map_info = _load_outcome_map(args.map, args.outcome)
    cases = {
        cause: build_case(
            cause,
            position_box(np.array(PAPER_CONOPS.start_xy), PAPER_CONOPS.initial_half_width),
            np.array(PAPER_CONOPS.target_xy),
            horizon=PAPER_HORIZON if args.horizon is None else args.horizon,
            period_steps=PAPER_PERIOD_STEPS if args.period_steps is None else args.period_steps,
        )
        for cause in HAZARD_CAUSES
    }
    return _Problem(
        cases, hazard_map, map_info, shared_fit_domain(list(cases.values())), LQR_Q, LQR_R
    )


def _city_problem(args: SolveRequest) -> _Problem:
    """The reproduction's Philadelphia scenario (``prreach_gcs.scenarios.settings``)."""
    if args.map != "paper":
        raise ValueError("--conops philadelphia flies on the Philadelphia maps; drop --map")
    sc = scenario("philadelphia")
    sc = replace(
        sc,
        horizon=sc.horizon if args.horizon is None else args.horizon,
        period_steps=sc.period_steps if args.period_steps is None else args.period_steps,
    )
    hazard_map = sc.named.maps[args.outcome]
    map_info = {
        "kind": type(hazard_map).__name__,
        "sha256": hazard_map.content_hash(),
        "name": sc.named.name,
        "outcome": args.outcome,
        "units": sc.named.units,
        "values": "lambda times the probability of losing control in one risk step",
    }
    return _Problem(reproduce.cases(sc), hazard_map, map_info, reproduce.fit_domain(sc), sc.Q, sc.R)


def _solve(
    case: PrrCase, surrogate: PolynomialSurrogate, hazard_map: HazardMap, args: SolveRequest
) -> PrrResult:
    """The pipeline on the whole CONOPS, or from the nominal flight's set at ``--online-from``."""
    if args.online_from is not None:
        case = case.from_step(args.online_from)
    return case.solve(hazard_map, surrogate=surrogate, form=args.form)


def _load_outcome_map(spec: str, outcome: str) -> tuple[HazardMap, dict]:
    named = load_map(spec)
    if outcome not in named.maps:
        raise MapDataError(f"map {spec!r} has no {outcome!r} layer (has {', '.join(named.maps)})")
    hazard_map = named.maps[outcome]
    if isinstance(hazard_map, GridMap):
        info = {
            "kind": "grid",
            "extent": list(hazard_map.extent),
            "values": hazard_map.values.tolist(),
        }
    else:
        info = {
            "kind": type(hazard_map).__name__,
            "path": spec,
            "sha256": hazard_map.content_hash(),
        }
    info.update({"name": named.name, "outcome": outcome, "units": named.units})
    if Path(spec).is_file():
        info["sha256_file"] = hashlib.sha256(Path(spec).read_bytes()).hexdigest()
    return hazard_map, info


def _result_json(
    case: PrrCase,
    solution: PrrResult,
    surrogate: PolynomialSurrogate,
    fit: FitReport,
    problem: _Problem,
    args: SolveRequest,
) -> dict:
    conops = solution.conops  # from the onset's set, for an online solve
    model = case.model
    return {
        "engine_version": __version__,
        "mode": "offline" if args.online_from is None else "online",
        "online_from": args.online_from,
        "cause": case.cause.value,
        "outcome": args.outcome,
        "form": args.form,
        "problem": {
            "A": model.A.tolist(),
            "B": model.B.tolist(),
            "Bw": model.Bw.tolist(),
            "dt": model.dt,
            "risk_period_steps": conops.period_steps,
            "horizon": conops.horizon,
            "coordinates": "tracking error x - x_ref; footprints are shifted by reference_xy",
            "X0": conops.initial_set.to_dict(),
            "W": None if conops.disturbance is None else conops.disturbance.to_dict(),
            "disturbance_model": _disturbance_model(conops.period_steps),
            "wind_m_s": list(PAPER_WIND) if conops.disturbance is not None else None,
            "wind_model": WindModel().__dict__ if conops.disturbance is not None else None,
            "target": conops.target_xy.tolist(),
            "reference_xy": conops.reference_xy.tolist(),
            "conops": args.conops,
            "map": problem.map_info,
            "lambda": "the map's values are lambda (probability density of the outcome)",
            "surrogate": surrogate.to_dict(),
            "surrogate_fit": fit.to_dict(),
            "lqr_weights": {"Q": np.diag(problem.Q).tolist(), "R": np.diag(problem.R).tolist()},
            "decay_rate_per_s": case.decay_rate_per_s,
        },
        "K_lqr": case.K_lqr.tolist(),
        "K": solution.K.tolist(),
        "thresholds": solution.thresholds.tolist(),
        "thresholds_from": "nominal LQR, no hazard, on the exact map; capped at the LQR's own "
        "exact step risks; floored (verification.threshold_floor_relative)",
        "steps": solution.steps(),
        "verification": solution.verification(),
        "claim": solution.claim.value,
        "lqr": solution.baseline.to_dict(),
        "prr": solution.result.to_dict(),
        "solve_time_s": solution.solve_time_s,
        "iterations": solution.iterations,
        "evaluations": solution.evaluations,
        "constraints_hold": solution.constraints_hold,
        "stable": solution.stable,
        "within_fit_domain": solution.within_domain,
        "verified": solution.verified,
        "worst_violation": solution.worst_violation,
        "message": solution.explain(),
    }


def _disturbance_model(period_steps: int) -> dict:
    """How ``W`` enters the reach sets, for anyone re-deriving them from the result."""
    return {
        "model_steps_per_gust": period_steps,
        "gust": "one w in W, held constant over the model steps of a risk step; a new w at "
        "every risk step (W is null: no disturbance)",
        "closed_loop": "x+ = D x + Bw w at every model step, D = A - B K",
        "risk_step": "Phi = D^N, Gamma = sum_{i<N} D^i Bw, "
        "Z(k) = Phi^k X0 + sum_{l<k} Phi^l Gamma W (exact, no order reduction)",
    }


def summary(result: dict, solution: PrrResult) -> str:
    """The human-readable lines of a solve: risks, distances, stability, time, verdict."""
    lqr, prr = result["lqr"], result["prr"]
    lines = [
        f"PRR-{result['mode']} | cause {result['cause']} | outcome {result['outcome']} | "
        f"form {result['form']} | map {result['problem']['map']['name']}",
        f"  risk (exact map)   LQR {lqr['risk_exact']:.4g}   PRR {prr['risk_exact']:.4g}",
        f"  risk (optimiser)   LQR {lqr['risk']:.4g}   PRR {prr['risk']:.4g}",
        f"  final distance     LQR {lqr['final_distance']:.3f}   PRR {prr['final_distance']:.3f}",
        f"  constraints hold {result['constraints_hold']} | stable {result['stable']} "
        f"(spectral radius {prr['spectral_radius']:.5f}) | {result['iterations']} iterations, "
        f"{1000 * result['solve_time_s']:.1f} ms | claim {result['claim']}",
        f"  {solution.explain()}",
    ]
    return "\n".join(lines)

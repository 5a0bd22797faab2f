"""The one pipeline: verified on the exact map, an honest weaker claim, and the only caller of
the optimiser."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from prreach_gcs.engine.evaluation import (
    THRESHOLD_FLOOR,
    Claim,
    check_gains,
    evaluate_gain,
    nominal_thresholds,
)
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.engine.pipeline import shared_fit_domain
from prreach_gcs.engine.surrogate import fit_surrogate
from prreach_gcs.maps.registry import load_map

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("outcome", ["person", "building"])
@pytest.mark.parametrize("cause", ["rotor", "sensor", "wind"])
def test_paper_grid_solves_are_verified_on_the_exact_map(paper_cases, cause, outcome):
    case, hazard_map = paper_cases[cause], load_map("paper").maps[outcome]
    solution = case.solve(hazard_map)
    assert solution.claim is Claim.MEETS_THRESHOLDS, solution.explain()
    # Re-checked here from scratch: the flown gains, exactly integrated, against the nominal
    # LQR's exact step risks (floored, and capped at the cause's LQR's own).
    flown = evaluate_gain(case.model, case.conops, solution.K, hazard_map)
    nominal = nominal_thresholds(case.nominal_model, case.conops, case.K_nominal, hazard_map)
    lqr = evaluate_gain(case.model, case.conops, case.K_lqr, hazard_map).step_risk
    floor = THRESHOLD_FLOOR * nominal.max()
    np.testing.assert_allclose(solution.thresholds, np.minimum(np.maximum(nominal, floor), lqr))
    assert np.all(flown.step_risk <= solution.thresholds + 1e-9 * solution.thresholds.max())
    assert flown.spectral_radius < 1.0
    np.testing.assert_allclose(solution.exact_margin, solution.thresholds - flown.step_risk)


def test_the_surrogate_alone_is_tightened_until_the_exact_risks_hold(paper_cases):
    """Optimising on the surrogate only: rounds tighten its thresholds by the exact excess."""
    case, hazard_map = paper_cases["rotor"], load_map("paper").maps["building"]
    domain = shared_fit_domain(list(paper_cases.values()))
    surrogate = fit_surrogate(hazard_map, 3, domain=domain)[0]
    solution = case.solve(hazard_map, surrogate=surrogate, optimise_on="surrogate")
    assert solution.optimised_on == "surrogate" and solution.rounds > 1
    assert solution.verified, solution.explain()
    steps = solution.steps()
    assert np.all(np.array(steps["exact_risk"]) <= solution.thresholds + solution.check.tolerance)
    # The last round held the surrogate below the paper's surrogate thresholds somewhere.
    first = np.minimum(
        nominal_thresholds(case.nominal_model, case.conops, case.K_nominal, surrogate),
        evaluate_gain(case.model, case.conops, case.K_lqr, surrogate).step_risk,
    )
    assert np.any(np.array(steps["optimiser_threshold"]) < first)


def test_unmeetable_thresholds_give_the_weaker_claim_never_verified(paper_cases):
    case, hazard_map = paper_cases["wind"], load_map("paper").maps["person"]
    lqr = evaluate_gain(case.model, case.conops, case.K_lqr, hazard_map).step_risk
    solution = case.solve(hazard_map, cap=0.3 * lqr, max_rounds=4)  # 70 % off every step
    assert solution.claim is Claim.IMPROVES_ON_CURRENT and not solution.verified
    assert not solution.constraints_hold and solution.stable
    assert not np.array_equal(solution.K, case.K_lqr)
    assert solution.check.risk_exact <= solution.check.risk_exact_current
    assert solution.check.risk_exact_current == pytest.approx(1 - np.prod(1 - lqr))
    assert "no higher than the current gains'" in solution.explain()


def test_check_gains_claims():
    r, bound = np.array([1e-3, 2e-3]), 0.995
    assert check_gains(np.array([1e-3, 1e-3]), r, 0.99, bound).claim is Claim.MEETS_THRESHOLDS
    assert check_gains(np.array([1e-3, 1e-3]), r, 1.01, bound).claim is Claim.NONE  # unstable
    worse, better = np.array([3e-3, 3e-3]), np.array([1.5e-3, 3e-3])
    assert check_gains(worse, r, 0.99, bound).claim is Claim.NONE
    improves = check_gains(better, r, 0.99, bound, current_step_risk_exact=worse)
    assert improves.claim is Claim.IMPROVES_ON_CURRENT and improves.worst_step == 1
    assert check_gains(worse, r, 0.99, bound, current_step_risk_exact=better).claim is Claim.NONE


def test_stable_means_within_the_decay_margin_the_optimiser_enforces(paper_cases):
    case = paper_cases["rotor"]
    bound = case.radius_bound
    assert bound == pytest.approx(np.exp(-case.decay_rate_per_s * case.model.dt))
    assert bound < 1.0
    meets = np.array([1e-3, 1e-3]), np.array([1e-3, 2e-3])
    slow = check_gains(*meets, 0.5 * (bound + 1.0), bound)  # Schur-stable, but decays too slowly
    assert not slow.stable and slow.claim is Claim.NONE
    edge = check_gains(*meets, bound, bound)  # the optimiser's constraint, met with equality
    assert edge.stable and edge.claim is Claim.MEETS_THRESHOLDS


def test_off_map_steps_get_the_stated_floor(paper_cases):
    case = paper_cases["rotor"]
    off_map = GridMap((100.0, 101.0, 100.0, 101.0), np.ones((2, 2)))  # far from the flight
    on_map = GridMap((-20.0, 20.0, -20.0, 20.0), np.full((4, 4), 0.5))
    combined = case.thresholds(on_map)
    assert np.all(combined == pytest.approx(0.5))
    assert np.all(case.thresholds(off_map) == 0.0)  # nothing to floor against: all zero


def test_the_pipeline_is_the_only_caller_of_the_optimiser():
    callers = sorted(
        str(path.relative_to(ROOT))
        for folder in ("prreach_gcs", "bench", "scripts", "sim")
        for path in (ROOT / folder).rglob("*.py")
        if re.search(r"\bsolve_prr\(", path.read_text(encoding="utf-8"))
    )
    assert callers == ["prreach_gcs/engine/optimize.py", "prreach_gcs/engine/pipeline.py"]
    definition = (ROOT / "prreach_gcs/engine/optimize.py").read_text(encoding="utf-8")
    assert len(re.findall(r"\bsolve_prr\(", definition)) == 1  # its definition only


def test_reference_gains_that_meet_the_thresholds_are_the_answer(paper_cases):
    case, hazard_map = paper_cases["rotor"], load_map("paper").maps["person"]
    offline = case.solve(hazard_map)
    again = replace(case, K_reference=offline.K).solve(hazard_map)
    assert again.verified and again.rounds == 1 and again.iterations == 0
    np.testing.assert_array_equal(again.K, offline.K)


def test_an_anytime_online_solve_seeks_feasibility_on_the_exact_map(paper_cases):
    case, hazard_map = paper_cases["wind"], load_map("paper").maps["person"]
    online = case.from_step(10)
    solution = online.solve(hazard_map, time_budget_s=60.0)  # ample: no timing is asserted
    assert solution.verified, solution.explain()
    assert solution.optimised_on == "exact" and solution.surrogate is None  # none was fitted
    assert solution.optimizer_message.startswith("feasibility search: ")
    flown = evaluate_gain(online.model, online.conops, solution.K, hazard_map)
    assert np.all(flown.step_risk <= solution.thresholds + solution.check.tolerance)


def test_tightening_stays_finite_where_the_exact_risk_is_zero():
    # A reproduction flight (paper grids, sensor error, person, trial 47) whose nominal
    # thresholds are rounding-sized and partly negative: an exact zero "breaks" such a
    # threshold, and dividing by it made the next round's bounds NaN.
    from types import SimpleNamespace

    from prreach_gcs.engine.pipeline import _tightened

    thresholds = np.array([-4e-19, 2e-20, -1e-19, 3e-19])
    exact = np.array([0.0, 6e-4, 0.0, 1.7e-3])
    flown = SimpleNamespace(exact_steps=exact, step_risk=np.array([1e-3, 1e-3, 0.0, 1e-3]))
    check = check_gains(exact, thresholds, 0.99, 0.995)
    bounds = np.full(4, 1e-3)
    tightened = _tightened(bounds, flown, thresholds, check, reaction_steps=0)
    assert np.all(np.isfinite(tightened))
    assert np.all(tightened <= bounds)  # never loosened
    assert np.all(tightened[exact > thresholds + check.tolerance] < bounds[0])

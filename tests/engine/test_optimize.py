"""PRR optimiser: exact Jacobians, verified solutions, online solves, clear failures."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import OptimizeResult

from prreach_gcs.engine.constraints import StabilityBound, StepRisks, parametrisation
from prreach_gcs.engine.dynamics import spectral_radius
from prreach_gcs.engine.errors import GeometryError, InfeasibleError, NonFiniteError
from prreach_gcs.engine.evaluation import evaluate_gain, in_domain, nominal_thresholds
from prreach_gcs.engine.optimize import STALL_ITERATIONS, _Watch, solve_prr
from prreach_gcs.engine.problem import position_box
from prreach_gcs.engine.reach import reach_operators
from prreach_gcs.engine.surrogate import fit_surrogate
from prreach_gcs.engine.zonotope import Zonotope


def surrogate_thresholds(case, surrogate):
    """The paper's thresholds on the optimiser's own integrand (the pipeline's are exact)."""
    return nominal_thresholds(case.nominal_model, case.conops, case.K_nominal, surrogate)


def solve_on(case, surrogate, **options):
    """The optimiser alone on the paper's problem (what the pipeline's first round solves)."""
    return solve_prr(
        case.model, case.conops, surrogate, surrogate_thresholds(case, surrogate), case.K_lqr,
        **options,
    )  # fmt: skip


@pytest.mark.parametrize(("cause", "form"), [("rotor", "k"), ("wind", "k"), ("sensor", "paper")])
def test_jacobian_matches_finite_differences(paper_cases, paper_surrogate, cause, form):
    case = paper_cases[cause]
    D0, directions = parametrisation(form, case.model, case.K_lqr)
    objective = StepRisks(case.model, case.conops, paper_surrogate, D0, directions)
    rng = np.random.default_rng(0)
    theta = 1e-3 * rng.normal(size=directions.count)
    _, jac = objective.risks(theta)
    for i in rng.choice(directions.count, size=8, replace=False):
        step = np.zeros_like(theta)
        step[i] = 1e-6
        numeric = (objective.risks(theta + step)[0] - objective.risks(theta - step)[0]) / 2e-6
        np.testing.assert_allclose(jac[:, i], numeric, rtol=1e-4, atol=1e-9)


@pytest.mark.parametrize("cause", ["rotor", "sensor", "wind"])
def test_stability_bound_is_a_tight_smooth_upper_bound(paper_cases, paper_surrogate, cause):
    case = paper_cases[cause]
    D0, directions = parametrisation("k", case.model, case.K_lqr)
    stability = StabilityBound(StepRisks(case.model, case.conops, paper_surrogate, D0, directions))
    rng = np.random.default_rng(1)
    theta = 1e-2 * rng.normal(size=directions.count)
    bound, gradient = stability(theta)
    radius = spectral_radius(D0 + np.tensordot(theta, directions.tensor(), axes=1))
    assert radius <= bound <= radius + np.log(12) / StabilityBound.SHARPNESS
    step = 1e-7 * rng.normal(size=theta.shape)
    numeric = stability(theta + step)[0] - stability(theta - step)[0]
    assert numeric == pytest.approx(2 * gradient @ step, rel=1e-3, abs=1e-12)


@pytest.mark.parametrize("cause", ["rotor", "sensor", "wind"])
def test_offline_solution_is_verified_and_no_riskier(
    paper_cases, paper_surrogate, paper_person_map, cause
):
    case = paper_cases[cause]
    solution = solve_on(case, paper_surrogate)
    assert solution.constraints_hold and solution.stable
    # Re-check independently with the gains that would be flown.
    again = evaluate_gain(case.model, case.conops, solution.K, paper_surrogate)
    assert np.all(again.step_risk <= solution.thresholds)
    assert again.spectral_radius < 1
    assert solution.result.risk <= solution.baseline.risk
    if np.any(solution.baseline.step_risk > surrogate_thresholds(case, paper_surrogate)):
        assert solution.result.risk < solution.baseline.risk


def test_online_solution_from_a_nominal_set(paper_cases, paper_surrogate, paper_person_map):
    case = paper_cases["rotor"]
    current = case.nominal_set_at(10)
    solution = case.from_step(10, current).solve(paper_person_map, surrogate=paper_surrogate)
    assert solution.verified
    assert solution.thresholds.shape == (case.conops.horizon - 10,)


def test_paper_form_reports_what_is_flown(paper_cases, paper_surrogate):
    case = paper_cases["sensor"]
    solution = solve_on(case, paper_surrogate, form="paper")
    flown = evaluate_gain(case.model, case.conops, solution.K, paper_surrogate)
    np.testing.assert_allclose(solution.result.step_risk, flown.step_risk)
    assert solution.constraints_hold == bool(np.all(flown.step_risk <= solution.thresholds))


def test_infeasible_thresholds_are_reported_not_hidden(paper_cases, paper_surrogate):
    case = paper_cases["rotor"]
    impossible = np.full(case.conops.horizon, -1.0)
    solution = solve_prr(
        case.model, case.conops, paper_surrogate, impossible, case.K_lqr, max_iterations=20
    )
    assert not solution.constraints_hold
    with pytest.raises(InfeasibleError, match=r"risk step \d+: p = .* exceeds r = -1"):
        solution.raise_if_infeasible()


def test_a_search_that_cannot_approach_feasibility_gives_up_early(paper_cases, paper_surrogate):
    case = paper_cases["sensor"]
    impossible = np.full(case.conops.horizon, -1.0)
    solution = solve_prr(case.model, case.conops, paper_surrogate, impossible, case.K_lqr)
    assert not solution.verified
    assert solution.iterations < 200  # the iteration limit it would otherwise run to
    # SLSQP's own line-search failure (SciPy >= 1.16) or our stall stop ends it; either way
    # the least-violating iterate is what comes back.
    assert "no feasible iterate; least-violating one returned" in solution.optimizer_message


class _NoProgress:
    """Margins that never become feasible and never shrink: a search going nowhere."""

    def feasible(self, theta: np.ndarray) -> bool:
        return False

    def admissible(self, theta: np.ndarray) -> bool:
        return True

    def violation(self, theta: np.ndarray) -> float:
        return 1.0


def test_the_stall_stop_ends_a_search_after_its_iterations_without_progress():
    theta = np.zeros(3)
    watch = _Watch(_NoProgress(), theta, deadline=None)  # type: ignore[arg-type]
    step = OptimizeResult(x=theta)
    for _ in range(STALL_ITERATIONS):
        watch(step)
    with pytest.raises(StopIteration):
        watch(step)
    assert watch.stop_reason == f"no progress towards feasibility in {STALL_ITERATIONS} iterations"


def test_nan_gains_and_flat_sets_get_clear_errors(paper_cases, paper_surrogate):
    case = paper_cases["rotor"]
    bad = case.K_lqr.copy()
    bad[0, 0] = np.nan
    with pytest.raises(NonFiniteError, match="K_ref contains NaN"):
        solve_prr(
            case.model,
            case.conops,
            paper_surrogate,
            surrogate_thresholds(case, paper_surrogate),
            bad,
        )
    flat = case.conops.remaining(0, Zonotope.point(np.r_[5.5, 6.0, np.zeros(10)]))
    with pytest.raises(GeometryError, match="zero area"):
        evaluate_gain(case.model, flat, case.K_lqr, paper_surrogate)
    line = case.conops.remaining(0, Zonotope(np.zeros(12), np.eye(12)[:, :1]))
    with pytest.raises(GeometryError, match="position-uncertainty box"):
        evaluate_gain(case.model, line, case.K_lqr, paper_surrogate)


def test_position_box_shape():
    box = position_box(np.array([1.0, 2.0]), 0.5)
    assert box.dim == 12 and box.n_generators == 2


def test_steps_the_gains_cannot_move_verify_at_equality(paper_cases):
    """Over a uniform map every footprint's risk is the map's value whatever the gains, so the
    thresholds are met with equality up to rounding: that must verify, with the gains kept."""
    from prreach_gcs.engine.hazard import GridMap
    from prreach_gcs.engine.surrogate import fit_surrogate

    case = paper_cases["rotor"]
    uniform = GridMap((-20.0, 20.0, -20.0, 20.0), np.full((4, 4), 0.0994921))
    surrogate = fit_surrogate(uniform, 3, domain=uniform.bounds, resolution=20)[0]
    solution = case.solve(uniform, surrogate=surrogate)
    assert solution.verified, solution.explain()
    np.testing.assert_allclose(solution.K, case.K_lqr, atol=1e-9)


def test_footprints_outside_the_fit_domain_are_never_verified(paper_cases, paper_person_map):
    """A cubic fitted near the target extrapolates over the start: no verdict rests on that."""
    case = paper_cases["rotor"]
    near_target = fit_surrogate(paper_person_map, 3, domain=(-1.0, 1.0, -1.0, 1.0))[0]
    lqr = evaluate_gain(case.model, case.conops, case.K_lqr, near_target)
    assert not in_domain(lqr.footprints, near_target)
    loose = np.full(case.conops.horizon, 10.0)  # every risk constraint holds
    solution = solve_prr(case.model, case.conops, near_target, loose, case.K_lqr)
    assert solution.constraints_hold and solution.stable
    assert not solution.within_domain and not solution.verified
    assert "fit domain" in solution.explain()


def test_footprints_inside_the_fit_domain_pass(paper_cases, paper_surrogate):
    case = paper_cases["wind"]
    lqr = evaluate_gain(case.model, case.conops, case.K_lqr, paper_surrogate)
    assert in_domain(lqr.footprints, paper_surrogate)
    assert in_domain(lqr.footprints, object())  # an integrand without a domain: exact maps


def test_elastic_search_stops_at_the_first_feasible_gains(paper_cases, paper_person_map):
    """Anytime solves seek feasibility first (least worst violation) and stop when found: an
    online problem on the exact grid, whose LQR breaks its thresholds."""
    online = paper_cases["rotor"].from_step(10)
    thresholds = online.thresholds(paper_person_map)
    solution = solve_prr(
        online.model, online.conops, paper_person_map, thresholds, online.K_ref, elastic=True
    )
    assert np.any(solution.baseline.step_risk > thresholds)  # the LQR breaks some
    assert solution.constraints_hold and solution.stable, solution.explain()
    assert solution.optimizer_message == "feasibility search: feasible iterate found"
    again = evaluate_gain(online.model, online.conops, solution.K, paper_person_map)
    assert np.all(again.step_risk <= solution.thresholds + 1e-9 * solution.thresholds.max())


def test_a_spent_budget_stops_the_search_at_its_first_trial_point(paper_cases, paper_surrogate):
    """The deadline is checked at every new trial point, inside SLSQP's line search: with none
    left the start is handed back, judged honestly."""
    case = paper_cases["rotor"]
    solution = solve_on(case, paper_surrogate, time_budget_s=0.0)
    assert solution.optimizer_message == "time budget spent; no feasible iterate returned"
    assert solution.iterations == 0 and solution.evaluations == 0  # the start: K_ref, known
    np.testing.assert_array_equal(solution.K, case.K_lqr)
    assert not solution.constraints_hold and not solution.verified


def test_a_trial_gain_whose_reach_sets_overflow_is_infeasible_without_a_warning(
    paper_cases, paper_surrogate
):
    case = paper_cases["rotor"]
    D0, directions = parametrisation("k", case.model, case.K_lqr)
    objective = StepRisks(case.model, case.conops, paper_surrogate, D0, directions)
    theta = np.full(directions.count, 1e4)  # a line search's wild trial step
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning fails the test
        risks = objective.values(theta)
        inside = objective.in_domain(theta)
        ops = reach_operators(objective.closed_loop(theta), case.model.Bw, case.conops)
    assert ops.diverged
    np.testing.assert_array_equal(risks, np.ones(case.conops.horizon))  # certain failure
    assert not inside

"""The one gain-solve pipeline: footprints -> surrogate fit on their domain -> exact thresholds
-> solve -> verify on the exact map.

Every caller (the ``solve`` command, the reproduction, the service's assessment and online
response, the benchmarks) builds a :class:`PrrCase` and calls :meth:`PrrCase.solve`; it is the
only caller of the optimiser, :func:`~prreach_gcs.engine.optimize.solve_prr`.

The optimiser integrates a smooth polynomial surrogate of the map; the guarantee is made on the
exact map (:mod:`prreach_gcs.engine.evaluation`).  The gap is closed by an outer loop:

1. thresholds ``r_k`` are the nominal LQR's exact step risks, capped at the reference gains'
   own exact step risks (never riskier, at any step, than the gains the solve stays close to);
2. the first round solves the paper's problem on the surrogate (its own nominal thresholds,
   capped at the reference gains' surrogate risks);
3. after each solve the flown gains are evaluated exactly; every step whose exact risk ``e_k``
   exceeds ``r_k`` has its surrogate threshold lowered by the factor ``r_k / e_k`` (see
   :func:`_tightened`), and the problem is solved again from those gains; a run that stopped
   short of its own constraints is restarted from its least-violating iterate instead; until
   the exact risks hold, a round gets no closer, :data:`MAX_ROUNDS` rounds are spent or the
   time budget is.

Grids give exact gradients, so on a grid the optimiser first works on the exact map itself
(thresholds and constraints are then one and the same), and the surrogate rounds follow only if
that fails.  Every plan starts from the reference gains and from the nominal LQR, the closer to
the exact thresholds first; reference gains that already meet the thresholds are the answer.

Anytime solves (a ``time_budget_s``: online) seek feasibility first (the optimiser's elastic
form: least worst violation, stopping at the first feasible gains) on the exact map only, and a
round that ends short of feasibility is not restarted from its own end: it has reached the
least violation it can from there.

The result carries a :class:`~prreach_gcs.engine.evaluation.Claim`: ``meets_thresholds`` (the
guarantee), else ``improves_on_current`` for the least-violating gains found when their exact
risk over the window is no higher than with the current gains, else ``none``.

At ~565 lines this is over the project's 400: the outer loop (:class:`PrrCase`, ``_Search``,
``_Round``, ``_tightened``) and the result it builds (:class:`PrrResult`, whose accessors read
that loop's rounds and checks) are one algorithm that changes together; evaluation is already a
module of its own.  If it grows, :class:`PrrResult` is the piece to move out.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, cast

import numpy as np

from prreach_gcs.engine.blas import single_threaded_blas
from prreach_gcs.engine.dynamics import DEFAULT_DECAY_RATE_PER_S, Cause, LinearModel, radius_bound
from prreach_gcs.engine.errors import ArgumentError, InfeasibleError
from prreach_gcs.engine.evaluation import (
    THRESHOLD_FLOOR,
    Claim,
    GainCheck,
    GainEvaluation,
    check_gains,
    evaluate_gain,
    exact_thresholds,
    footprint_box,
    in_domain,
    nominal_thresholds,
    with_exact_risk,
)
from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.engine.optimize import Form, GainSolution, solve_prr
from prreach_gcs.engine.polygon import DifferentiableIntegrand, PolygonIntegrand
from prreach_gcs.engine.reach import Conops, Footprints, footprints, reach_operators, reach_sets
from prreach_gcs.engine.risk import step_risk
from prreach_gcs.engine.surrogate import FitReport, PolynomialSurrogate, fit_surrogate
from prreach_gcs.engine.zonotope import Zonotope

__all__ = ["MAX_ROUNDS", "FitSettings", "PrrCase", "PrrResult", "shared_fit_domain"]

# Optimiser runs of one pipeline solve, across integrands, starts, restarts and tightenings.
MAX_ROUNDS = 12


@dataclass(frozen=True)
class FitSettings:
    """How the surrogate is fitted when the caller does not pass one."""

    degree: int = 3
    resolution: int = 200  # samples per side of the fit domain
    margin: float = 0.25  # growth of the footprints' box, as a fraction of its larger side


@dataclass
class PrrResult:
    """A gain set from the pipeline and the evidence for its claim, step by step."""

    cause: Cause
    conops: Conops  # the problem solved (from the start set, for online solves)
    form: Form
    K: np.ndarray
    K_ref: np.ndarray
    thresholds: np.ndarray  # r_k on the exact map: floored, capped
    optimiser_thresholds: np.ndarray  # what the optimiser's integrand was held to, last round
    baseline: GainEvaluation  # K_ref: the optimiser's integrand and the exact map
    result: GainEvaluation  # K: the optimiser's integrand and the exact map
    check: GainCheck
    rounds: int
    solve_time_s: float  # the whole pipeline: fit, thresholds, every round, exact checks
    solution: GainSolution  # the optimiser's run that gave K
    optimised_on: str  # "exact" (the map itself) or "surrogate"
    surrogate: PolynomialSurrogate | None
    surrogate_step_risk: np.ndarray | None  # of K, when there is a surrogate
    fit: FitReport | None  # None when the caller passed the surrogate (or none was needed)
    reaction_steps: int = 0

    @property
    def claim(self) -> Claim:
        return self.check.claim

    @property
    def verified(self) -> bool:
        """Every exact step risk at or below its threshold and a stable loop (:attr:`stable`)."""
        return self.check.meets_thresholds

    @property
    def constraints_hold(self) -> bool:
        return self.check.worst_excess <= self.check.tolerance

    @property
    def stable(self) -> bool:
        """Spectral radius within the case's bound, the decay margin the optimiser enforces."""
        return self.check.stable

    @property
    def within_domain(self) -> bool:
        """Every flown footprint inside the surrogate's fit domain (informative: the claim
        rests on the exact map, not on the surrogate)."""
        return self.surrogate is None or in_domain(self.result.footprints, self.surrogate)

    @property
    def worst_violation(self) -> float:
        return self.check.worst_excess

    @property
    def exact_margin(self) -> np.ndarray:
        """``r_k - p_k`` on the exact map (negative where a threshold is broken)."""
        assert self.result.step_risk_exact is not None
        return self.thresholds - self.result.step_risk_exact

    @property
    def iterations(self) -> int:
        return self.solution.iterations

    @property
    def evaluations(self) -> int:
        return self.solution.evaluations

    @property
    def optimizer_message(self) -> str:
        return self.solution.optimizer_message

    def raise_if_infeasible(self) -> None:
        if not self.verified:
            raise InfeasibleError(self.explain())

    def explain(self) -> str:
        rounds = f"{self.rounds} round{'s' * (self.rounds != 1)}"
        if self.verified:
            return (
                "every exact step risk meets its threshold and the closed loop is stable "
                f"({rounds})"
            )
        k = self.check.worst_step
        parts = []
        if not self.constraints_hold:
            parts.append(
                f"risk step {k + 1}: exact p = {self.result.exact_steps[k]:.6g} exceeds "
                f"r = {self.thresholds[k]:.6g}"
            )
        if not self.stable:
            parts.append(
                f"closed loop not stable enough (spectral radius {self.result.spectral_radius:.6f}"
                f" > {self.check.radius_bound:.6f})"
            )
        if self.claim is Claim.IMPROVES_ON_CURRENT:
            parts.append(
                f"exact risk {self.check.risk_exact:.6g} is no higher than the current gains' "
                f"{self.check.risk_exact_current:.6g}"
            )
        return "; ".join(parts) + f" ({rounds}; optimiser: {self.optimizer_message})"

    def steps(self) -> dict[str, list[float]]:
        """Per step: surrogate and exact risks, what the optimiser was held to, the exact
        threshold and margin."""
        assert self.result.step_risk_exact is not None
        surrogate = self.surrogate_step_risk
        return {
            "surrogate_risk": None if surrogate is None else surrogate.tolist(),
            "optimiser_threshold": self.optimiser_thresholds.tolist(),
            "exact_risk": self.result.step_risk_exact.tolist(),
            "exact_threshold": self.thresholds.tolist(),
            "exact_margin": self.exact_margin.tolist(),
        }

    def verification(self) -> dict[str, Any]:
        """The claim and how it was judged, for a self-describing record."""
        return {
            "claim": self.claim.value,
            "on": "exact map",
            "optimised_on": self.optimised_on,
            "threshold_floor_relative": THRESHOLD_FLOOR,
            "rounding_tolerance": self.check.tolerance,
            "spectral_radius_bound": self.check.radius_bound,
            "worst_step": self.check.worst_step + 1,
            "worst_excess": self.check.worst_excess,
            "risk_exact": self.check.risk_exact,
            "risk_exact_current_gains": self.check.risk_exact_current,
            "rounds": self.rounds,
            "unconstrained_first_steps": self.reaction_steps,
        }


@dataclass(frozen=True)
class PrrCase:
    """One hazard cause on one CONOPS: models, the gains around it, and the pipeline."""

    cause: Cause
    model: LinearModel
    nominal_model: LinearModel
    conops: Conops
    K_lqr: np.ndarray  # the cause's LQR
    K_nominal: np.ndarray  # the nominal LQR (what defines the thresholds)
    decay_rate_per_s: float = DEFAULT_DECAY_RATE_PER_S  # required closed-loop decay (1/s)
    K_reference: np.ndarray | None = None  # what the solve stays close to (default: K_lqr)

    @property
    def K_ref(self) -> np.ndarray:
        return self.K_lqr if self.K_reference is None else self.K_reference

    @property
    def radius_bound(self) -> float:
        """The largest spectral radius of a stable closed loop (the decay margin)."""
        return radius_bound(self.model, self.decay_rate_per_s)

    # -- the problem from a start set -------------------------------------------------
    def from_step(self, start_step: int, current_set: Zonotope | None = None) -> PrrCase:
        """The case from risk ``start_step`` on, from ``current_set`` (error coordinates;
        default: the nominal flight's reach set there)."""
        if current_set is None:
            current_set = self.nominal_set_at(start_step)
        return replace(self, conops=self.conops.remaining(start_step, current_set))

    def nominal_set_at(self, step: int) -> Zonotope:
        """Reach set (error coordinates) at risk ``step`` of a nominal flight with the LQR."""
        if not 0 <= step < self.conops.horizon:
            raise ArgumentError(
                f"online start step must be in [0, {self.conops.horizon - 1}], got {step}"
            )
        if not step:
            return self.conops.initial_set
        D = self.nominal_model.A - self.nominal_model.B @ self.K_nominal
        return reach_sets(D, self.nominal_model.Bw, self.conops.prefix(step).calm())[-1]

    def nominal_state_at(self, initial_state: np.ndarray, step: int) -> np.ndarray:
        """Error state after ``step`` risk steps of a calm nominal flight from ``initial_state``."""
        D = self.nominal_model.A - self.nominal_model.B @ self.K_nominal
        phi = np.linalg.matrix_power(D, self.conops.period_steps)
        return np.linalg.matrix_power(phi, step) @ np.asarray(initial_state, dtype=float)

    # -- footprints and the fit domain ------------------------------------------------
    def footprints(self, K: np.ndarray, model: LinearModel | None = None) -> Footprints:
        model = model or self.model
        return footprints(
            reach_operators(model.A - model.B @ K, model.Bw, self.conops), self.conops
        )

    def domain_footprints(self) -> list[Footprints]:
        """What a surrogate must cover: the reference gains under the cause, the nominal
        flight that defines the thresholds."""
        return [self.footprints(self.K_ref), self.footprints(self.K_nominal, self.nominal_model)]

    def fit_domain(self, margin: float = FitSettings.margin) -> Bounds:
        return footprint_box(self.domain_footprints(), margin)

    def thresholds(self, hazard_map: HazardMap) -> np.ndarray:
        """The nominal LQR's exact step risks with no hazard, floored."""
        return exact_thresholds(self.nominal_model, self.conops, self.K_nominal, hazard_map)

    # -- the pipeline -----------------------------------------------------------------
    def solve(
        self,
        hazard_map: HazardMap,
        *,
        surrogate: PolynomialSurrogate | None = None,
        fit: FitSettings = FitSettings(),
        cap: np.ndarray | None = None,
        K_start: np.ndarray | None = None,
        K_current: np.ndarray | None = None,
        form: Form = "k",
        reaction_steps: int = 0,
        time_budget_s: float | None = None,
        max_iterations: int = 200,
        max_rounds: int = MAX_ROUNDS,
        optimise_on: Literal["auto", "exact", "surrogate"] = "auto",
        gradients: Literal["exact", "finite-difference"] = "exact",
    ) -> PrrResult:
        """Risk-bounded gains on this case's CONOPS, verified on ``hazard_map``.

        ``optimise_on``: what the optimiser integrates; ``"auto"`` takes the exact map when it
        has exact gradients (grids), else the surrogate.  ``surrogate``: the surrogate (default:
        fitted on :meth:`fit_domain` with ``fit`` when needed; its risks are reported).
        ``cap``: further per-step bounds on the exact thresholds (e.g. the fallback gains'
        exact risks).  ``K_start``: warm start.  ``K_current``: the gains flying now, for the
        ``improves_on_current`` claim (default: the reference gains).  ``time_budget_s``: the
        whole pipeline's deadline (anytime: the best gains found by then are judged; the search
        stops early enough for the final evaluations to end by then).
        ``gradients``: ``"finite-difference"`` is the paper prototype's way, for benchmarks.
        """
        with single_threaded_blas():
            return self._solve(
                hazard_map, surrogate=surrogate, fit=fit, cap=cap, K_start=K_start,
                K_current=K_current, form=form, reaction_steps=reaction_steps,
                time_budget_s=time_budget_s, max_iterations=max_iterations,
                max_rounds=max_rounds, optimise_on=optimise_on, gradients=gradients,
            )  # fmt: skip

    def _solve(
        self,
        hazard_map: HazardMap,
        *,
        surrogate: PolynomialSurrogate | None,
        fit: FitSettings,
        cap: np.ndarray | None,
        K_start: np.ndarray | None,
        K_current: np.ndarray | None,
        form: Form,
        reaction_steps: int,
        time_budget_s: float | None,
        max_iterations: int,
        max_rounds: int,
        optimise_on: str,
        gradients: Literal["exact", "finite-difference"],
    ) -> PrrResult:
        started = time.perf_counter()
        exact_map = self._evaluate(self.K_ref, hazard_map, hazard_map)
        # What is left to do after the search's deadline: the flown gains' evaluation (and the
        # surrogate's risks of them, reported), each about as costly as this one.
        reserve_s = (time.perf_counter() - started) * (1 + (surrogate is not None))
        thresholds = np.minimum(self.thresholds(hazard_map), exact_map.exact_steps)
        if cap is not None:
            thresholds = np.minimum(thresholds, cap)
        current = exact_map
        if K_current is not None and not np.array_equal(K_current, self.K_ref):
            current = self._evaluate(K_current, hazard_map, hazard_map)
        search = _Search(
            case=self, hazard_map=hazard_map, thresholds=thresholds, current=current,
            deadline=None if time_budget_s is None else started + time_budget_s - reserve_s,
            options={"form": form, "reaction_steps": reaction_steps,
                     "max_iterations": max_iterations, "gradients": gradients},
            max_rounds=max_rounds,
        )  # fmt: skip
        plans = [optimise_on]
        if optimise_on == "auto":  # the exact map when it has gradients, then the surrogate
            plans = ["exact", "surrogate"] if _differentiable(hazard_map) else ["surrogate"]
            if time_budget_s is not None:
                # An anytime solve whose feasibility search on the exact map itself ends short
                # of the thresholds has its answer (the least violation it could reach): the
                # surrogate's rounds, judged on the same map, would only spend the deadline.
                plans = plans[:1]
        fit_report = None
        baseline = exact_map
        for plan in plans:
            if plan == "exact":
                # "exact" is planned only for maps with gradients (_differentiable)
                integrand = cast(DifferentiableIntegrand, hazard_map)
            else:
                if surrogate is None:
                    surrogate, fit_report = fit_surrogate(
                        hazard_map, fit.degree, self.fit_domain(fit.margin), fit.resolution
                    )
                integrand = surrogate
                baseline = self._evaluate(self.K_ref, surrogate, hazard_map)
            starts = self._starts(
                K_start, thresholds, hazard_map, reaction_steps, exact_map,
                warm=time_budget_s is not None,
            )  # fmt: skip
            for K in starts:
                if search.run(plan, integrand, K, baseline) or search.out_of_time():
                    break
            if search.met() or search.out_of_time():
                break
        best = min(search.rounds, key=lambda r: _rank(r.check))
        surrogate_risk = None
        if surrogate is not None:
            surrogate_risk = step_risk(best.flown.footprints, surrogate)
        return PrrResult(
            cause=self.cause, conops=self.conops, form=form, K=best.solution.K, K_ref=self.K_ref,
            thresholds=thresholds, optimiser_thresholds=best.bounds, baseline=baseline,
            result=best.flown, check=best.check, rounds=len(search.rounds),
            solve_time_s=time.perf_counter() - started, solution=best.solution,
            optimised_on=best.plan, surrogate=surrogate, surrogate_step_risk=surrogate_risk,
            fit=fit_report, reaction_steps=reaction_steps,
        )  # fmt: skip

    def _starts(
        self,
        K_start: np.ndarray | None,
        thresholds: np.ndarray,
        hazard_map: HazardMap,
        reaction_steps: int,
        reference: GainEvaluation,
        warm: bool = False,
    ) -> list[np.ndarray]:
        """Where the search starts: the given start (default: the reference gains) and the
        nominal LQR, which a cause often perturbs less than its own LQR departs from the
        nominal thresholds; the one with the smaller exact worst excess first, or with ``warm``
        (anytime solves: the offline set is the warm start) the given one first, unevaluated.
        Reference gains that already meet the thresholds are the answer (no change), so they
        start alone.  ``reference``: the reference gains' exact evaluation."""
        first = self.K_ref if K_start is None else K_start

        def excess(K: np.ndarray) -> float:
            known = np.array_equal(K, self.K_ref)
            p = (reference if known else self._evaluate(K, hazard_map, hazard_map)).exact_steps
            return float(np.max((p - thresholds)[reaction_steps:]))

        if np.array_equal(first, self.K_nominal):
            return [first]
        if np.array_equal(first, self.K_ref):
            held = check_gains(
                reference.exact_steps, thresholds, reference.spectral_radius,
                self.radius_bound, first_step=reaction_steps,
            )  # fmt: skip
            if held.meets_thresholds:
                return [first]
        return [first, self.K_nominal] if warm else sorted([first, self.K_nominal], key=excess)

    def _evaluate(
        self, K: np.ndarray, integrand: PolygonIntegrand, hazard_map: HazardMap
    ) -> GainEvaluation:
        return evaluate_gain(self.model, self.conops, K, integrand, hazard_map)


@dataclass
class _Search:
    """The rounds of one pipeline solve (see the module docstring), across integrands and
    starts, all judged against the same exact thresholds."""

    case: PrrCase
    hazard_map: HazardMap
    thresholds: np.ndarray
    current: GainEvaluation
    deadline: float | None
    options: dict[str, Any]
    max_rounds: int
    rounds: list[_Round] = field(default_factory=list)

    def out_of_time(self) -> bool:
        """Whether to stop; one round always runs (with a spent budget the optimiser stops
        after its first iteration), so there is always a result to judge."""
        spent = self.deadline is not None and time.perf_counter() >= self.deadline
        return bool(self.rounds) and (spent or len(self.rounds) >= self.max_rounds)

    def met(self) -> bool:
        return any(r.check.meets_thresholds for r in self.rounds)

    def run(
        self, plan: str, integrand: DifferentiableIntegrand, K: np.ndarray, baseline: GainEvaluation
    ) -> bool:
        """Rounds from ``K`` on ``integrand`` until the thresholds hold (True) or not."""
        bounds = self.thresholds
        if plan == "surrogate":
            # First the paper's problem on the surrogate: its own nominal thresholds, capped
            # at the reference gains' surrogate risks.
            case = self.case
            nominal = nominal_thresholds(case.nominal_model, case.conops, case.K_nominal, integrand)
            bounds = np.minimum(nominal, baseline.step_risk)
        best_excess = np.inf
        while not self.out_of_time():
            last = self._round(plan, integrand, K, bounds, baseline)
            self.rounds.append(last)
            if last.check.meets_thresholds:
                return True
            if last.check.worst_excess >= best_excess:
                return False  # no closer than the previous round
            best_excess, start, K = last.check.worst_excess, K, last.solution.K
            if last.solution.constraints_hold:  # the integrand's problem held: tighten it
                bounds = _tightened(bounds, last.flown, self.thresholds, last.check, self.reaction)
            elif self.elastic or np.array_equal(K, start):
                # The least violation the search could reach from here (an elastic round's
                # local minimum of the worst violation), or no move at all: a restart from the
                # same gains would repeat the round.
                return False
            # else SLSQP stopped short (a failed line search, a stall): restart it from its
            # least-violating iterate with a fresh Hessian, as long as that gets closer.
        return False

    @property
    def elastic(self) -> bool:
        """Anytime solves seek feasibility first (see :func:`solve_prr`'s ``elastic``)."""
        return self.deadline is not None

    @property
    def reaction(self) -> int:
        return int(self.options["reaction_steps"])

    def _round(
        self,
        plan: str,
        integrand: DifferentiableIntegrand,
        K: np.ndarray,
        bounds: np.ndarray,
        baseline: GainEvaluation,
    ) -> _Round:
        case = self.case
        remaining = None if self.deadline is None else self.deadline - time.perf_counter()
        solution = solve_prr(
            case.model, case.conops, integrand, bounds, case.K_ref,
            decay_rate_per_s=case.decay_rate_per_s, K_start=K, cap_at_baseline=False,
            time_budget_s=remaining, baseline=baseline, elastic=self.elastic, **self.options,
        )  # fmt: skip
        flown = with_exact_risk(solution.result, self.hazard_map, integrand)
        moved = not np.array_equal(solution.K, self.current.K)  # current gains improve nothing
        check = check_gains(
            flown.exact_steps, self.thresholds, flown.spectral_radius, case.radius_bound,
            current_step_risk_exact=self.current.step_risk_exact if moved else None,
            first_step=self.reaction,
        )  # fmt: skip
        return _Round(plan, solution, flown, check, bounds)


@dataclass(frozen=True)
class _Round:
    """One optimiser run of the pipeline and its exact check."""

    plan: str  # "exact" or "surrogate": what the optimiser integrated
    solution: GainSolution
    flown: GainEvaluation
    check: GainCheck
    bounds: np.ndarray  # what the optimiser's integrand was held to


def _tightened(
    bounds: np.ndarray,
    flown: GainEvaluation,
    thresholds: np.ndarray,
    check: GainCheck,
    reaction_steps: int,
) -> np.ndarray:
    """Surrogate thresholds for the next round: every step whose exact risk ``e_k`` exceeds
    ``r_k`` gets ``min(s_k, q_k) * r_k / e_k`` (``q_k`` its surrogate risk), i.e. the surrogate
    is assumed to keep its relative error there; where ``q_k <= 0`` the excess is subtracted
    instead, and so where ``e_k <= 0`` (a threshold of rounding size, below zero, is broken
    by an exact zero).  Monotone: no threshold is ever loosened, so the rounds end."""
    exact, surrogate = flown.exact_steps, flown.step_risk
    broken = exact - thresholds > check.tolerance
    broken[:reaction_steps] = False
    base = np.minimum(bounds, surrogate)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (base > 0) & (exact > 0)
        scaled = np.where(ratio, base * thresholds / exact, base - (exact - thresholds))
    return np.where(broken, np.minimum(bounds, scaled), bounds)


def _differentiable(hazard_map: HazardMap) -> bool:
    """Whether the map gives exact gradients of its polygon integrals (grids do)."""
    return callable(getattr(hazard_map, "polygon_integral_gradient", None))


def _rank(check: GainCheck) -> tuple[int, float]:
    """Order of preference among the rounds: the stronger claim, then the smaller excess."""
    order = {Claim.MEETS_THRESHOLDS: 0, Claim.IMPROVES_ON_CURRENT: 1, Claim.NONE: 2}
    return order[check.claim], check.worst_excess


def shared_fit_domain(cases: Sequence[PrrCase], margin: float = FitSettings.margin) -> Bounds:
    """One domain covering every case's footprints, so several causes share one surrogate."""
    return footprint_box([fp for case in cases for fp in case.domain_footprints()], margin)

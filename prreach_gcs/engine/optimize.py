"""Risk-bounded gains: PRR-offline and PRR-online (paper, Section III-C).

Two forms of the same problem, both solved by SLSQP with exact Jacobians:

* ``"k"`` (default): minimise ``||K' - K||_F^2`` over the 48 gains ``K'`` subject to
  ``p(Z_k(A - B K')) <= r_k`` for every risk step and a Schur-stable closed loop with a decay
  margin.  What is optimised is what is flown.
* ``"paper"``: the paper's D-form, minimise ``||(A - B K) - D||_F^2`` over the 144 entries of
  ``D`` subject to the same risk constraints on ``Z_k(D)``, then ``K' = pinv(B) (A - D)``.  That
  ``D`` is generally not realisable as ``A - B K'``, so the constraints can fail for the gains
  actually flown; the result says so.

Every result re-evaluates each constraint with the ``K'`` that would be flown, with the
integrand the optimiser used.  Whether the gains hold on the exact map is the business of
:mod:`prreach_gcs.engine.evaluation` and :mod:`prreach_gcs.engine.pipeline`, the one caller.

The constraints, their exact Jacobians and the margins SLSQP sees are
:mod:`prreach_gcs.engine.constraints`; this module is the SLSQP driver: the minimal-change and
elastic (feasibility-first) objectives, the anytime budget, stall stops and what is handed
back.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import OptimizeResult, minimize

from prreach_gcs.engine.constraints import (
    Form,
    Margins,
    OutOfTimeError,
    StabilityBound,
    StepRisks,
    parametrisation,
)
from prreach_gcs.engine.dynamics import (
    DEFAULT_DECAY_RATE_PER_S,
    N_INPUTS,
    N_STATES,
    LinearModel,
    is_stable,
    radius_bound,
)
from prreach_gcs.engine.errors import ArgumentError, InfeasibleError, check_matrix
from prreach_gcs.engine.evaluation import ROUNDING, GainEvaluation, evaluate_gain, in_domain
from prreach_gcs.engine.polygon import DifferentiableIntegrand
from prreach_gcs.engine.reach import Conops

__all__ = ["Form", "GainSolution", "solve_prr"]

# SLSQP is stopped when its measure of progress (distance from feasibility until a feasible
# iterate is found, then the size of the change) has not improved by MIN_PROGRESS (relative)
# in STALL_ITERATIONS iterations: near a binding stability margin it otherwise zigzags to its
# iteration limit, and on an infeasible problem it wanders among unstable gains.
STALL_ITERATIONS = 30
MIN_PROGRESS = 0.01


@dataclass
class GainSolution:
    """A risk-bounded gain set and the evidence that it is one."""

    form: Form
    K: np.ndarray
    K_ref: np.ndarray
    thresholds: np.ndarray
    baseline: GainEvaluation
    result: GainEvaluation
    constraints_hold: bool
    stable: bool  # spectral radius within radius_bound: what the optimiser enforced
    radius_bound: float
    solve_time_s: float
    iterations: int
    evaluations: int
    optimizer_message: str
    worst_violation: float
    reaction_steps: int = 0
    within_domain: bool = True  # every footprint inside the surrogate's fit domain

    @property
    def verified(self) -> bool:
        return self.constraints_hold and self.stable and self.within_domain

    def raise_if_infeasible(self) -> None:
        if not self.verified:
            raise InfeasibleError(self.explain())

    def explain(self) -> str:
        if self.verified:
            return "all risk constraints hold and the closed loop is stable"
        parts = []
        if not self.constraints_hold:
            excess = (self.result.step_risk - self.thresholds)[self.reaction_steps :]
            k = self.reaction_steps + int(np.argmax(excess))
            parts.append(
                f"risk step {k + 1}: p = {self.result.step_risk[k]:.6g} exceeds r = "
                f"{self.thresholds[k]:.6g}"
            )
        if not self.stable:
            parts.append(
                f"closed loop not stable enough (spectral radius {self.result.spectral_radius:.6f}"
                f" > {self.radius_bound:.6f})"
            )
        if not self.within_domain:
            parts.append("footprints leave the surrogate's fit domain, where it means nothing")
        return "; ".join(parts) + f" (optimiser: {self.optimizer_message})"


def solve_prr(
    model: LinearModel,
    conops: Conops,
    integrand: DifferentiableIntegrand,
    thresholds: np.ndarray,
    K_ref: np.ndarray,
    *,
    form: Form = "k",
    decay_rate_per_s: float = DEFAULT_DECAY_RATE_PER_S,
    K_start: np.ndarray | None = None,
    cap_at_baseline: bool = True,
    gradients: Literal["exact", "finite-difference"] = "exact",
    reaction_steps: int = 0,
    time_budget_s: float | None = None,
    max_iterations: int = 200,
    baseline: GainEvaluation | None = None,
    elastic: bool = False,
) -> GainSolution:
    """Minimally change ``K_ref`` so every step risk stays under its threshold.

    Parameters
    ----------
    model
        Discrete model of the hazard cause (``A_c, B_c, B_w``).
    conops
        The problem from its first risk step (offline) or from the onset step (online: use
        :meth:`Conops.remaining` with the current state set).
    integrand
        What the optimiser integrates: the polynomial surrogate of the hazard map (the paper)
        or an exact grid map (:class:`~prreach_gcs.engine.hazard.GridMap`), both with exact
        gradients.
    thresholds
        ``r_k`` per risk step, e.g. :func:`nominal_thresholds`.
    K_ref
        The gains to stay close to (the cause's LQR).
    form
        ``"k"`` (48 unknowns, default) or ``"paper"`` (the D-form, 144 unknowns).
    K_start
        Warm start (e.g. the offline solution when solving online); K-form only.
    cap_at_baseline
        Also bound each step by the baseline's own step risk, ``min(r_k, p_k(K_ref))``.  The
        paper's ``r_k`` alone lets the optimiser trade a violated step for extra risk at steps
        with slack, so the total can end above the baseline's; with the cap the result is never
        riskier than ``K_ref``, and strictly less wherever ``K_ref`` breaks a threshold.
    gradients
        ``"exact"`` (default) or ``"finite-difference"``: SLSQP's own forward differences of
        the constraints, as the paper's prototype did; kept for benchmarks and cross-checks.

    reaction_steps
        Leave the first risk steps unconstrained: motion the vehicle is committed to before new
        gains can be active (solve and upload latency) cannot be bounded by them.  Their risk
        is still reported.
    time_budget_s
        Stop the optimiser after this long and return the best feasible iterate seen, else the
        least-violating stable one (an anytime solve for in-flight use); the result says
        whether it holds.  Checked at every new trial point, so the search stops inside a line
        search rather than after it.
    baseline
        ``K_ref``'s evaluation with ``integrand``, when the caller has it (saves one).
    elastic
        Seek feasibility first, as an anytime solve should: minimise ``t`` subject to every
        scaled risk margin ``>= -t`` (and the stability margin), which SLSQP can always
        linearise, so it neither wanders off nor stalls on incompatible subproblems; stop at
        the first feasible iterate (not the smallest change), or at a local minimum of the
        worst violation, which is then the least-violating answer.

    Returns
    -------
    GainSolution
        With ``constraints_hold`` and ``stable`` re-checked on the gains that would be flown.
    """
    started = time.perf_counter()
    K_ref = check_matrix("K_ref", K_ref, (N_INPUTS, N_STATES))
    thresholds = check_matrix("thresholds", thresholds, (conops.horizon,))
    if not 0 <= reaction_steps < conops.horizon:
        raise ArgumentError(
            f"reaction_steps must be in [0, {conops.horizon - 1}], got {reaction_steps}"
        )
    rho_max = radius_bound(model, decay_rate_per_s)
    D0, directions = parametrisation(form, model, K_ref)
    risks = StepRisks(model, conops, integrand, D0, directions)
    if baseline is None:
        baseline = evaluate_gain(model, conops, K_ref, integrand)
    risks.seed(baseline.footprints, baseline.step_risk)
    if cap_at_baseline:
        thresholds = np.minimum(thresholds, baseline.step_risk)
    active = slice(reaction_steps, None)
    scale = max(float(np.max(np.abs(thresholds))), float(np.max(np.abs(baseline.step_risk))), 1e-12)
    tolerance = ROUNDING * scale
    theta0 = np.zeros(directions.count)
    if K_start is not None and form == "k":
        theta0 = (check_matrix("K_start", K_start, (N_INPUTS, N_STATES)) - K_ref).ravel()
    if not theta0.any() and _holds(baseline, thresholds, active, tolerance, integrand, rho_max):
        theta, iterations, message = theta0, 0, "initial gains already satisfy every constraint"
    else:
        margins = Margins(risks, StabilityBound(risks), thresholds, active, scale, rho_max)
        theta, iterations, message = _search(
            theta0, margins, gradients == "exact", form, D0, K_ref, max_iterations,
            None if time_budget_s is None else started + time_budget_s, elastic,
        )  # fmt: skip
    K = (
        K_ref + theta.reshape(N_INPUTS, N_STATES)
        if form == "k"
        else np.linalg.pinv(model.B) @ (model.A - risks.closed_loop(theta))
    )
    unchanged = form == "k" and not theta.any()
    result = baseline if unchanged else evaluate_gain(model, conops, K, integrand)
    violation = float(np.max((result.step_risk - thresholds)[active]))
    return GainSolution(
        form=form,
        K=K,
        K_ref=K_ref,
        thresholds=thresholds,
        baseline=baseline,
        result=result,
        constraints_hold=bool(violation <= tolerance),
        stable=is_stable(result.spectral_radius, rho_max),
        radius_bound=rho_max,
        solve_time_s=time.perf_counter() - started,
        iterations=iterations,
        evaluations=risks.evaluations,
        optimizer_message=message,
        worst_violation=violation,
        reaction_steps=reaction_steps,
        within_domain=in_domain(result.footprints, integrand),
    )


def _holds(
    evaluation: GainEvaluation,
    thresholds: np.ndarray,
    active: slice,
    tolerance: float,
    integrand: DifferentiableIntegrand,
    rho_max: float,
) -> bool:
    """Every threshold met, stable (spectral radius within ``rho_max``), inside the
    integrand's domain."""
    risks_hold = np.all(evaluation.step_risk[active] <= thresholds[active] + tolerance)
    stable = is_stable(evaluation.spectral_radius, rho_max)
    return bool(risks_hold and stable and in_domain(evaluation.footprints, integrand))


def _search(
    theta0: np.ndarray,
    margins: Margins,
    exact: bool,
    form: Form,
    D0: np.ndarray,
    K_ref: np.ndarray,
    max_iterations: int,
    deadline: float | None,
    elastic: bool = False,
) -> tuple[np.ndarray, int, str]:
    """SLSQP from ``theta0`` (``elastic``: see :func:`solve_prr`); returns the final iterate, or
    the best feasible one seen if the final one is not feasible (e.g. when the deadline or a
    stall stopped the search), else the admissible (stable, inside the integrand's domain)
    iterate that came closest to feasibility (least violating), else ``theta0``."""
    size = theta0.size
    watch = _Watch(margins, theta0, deadline, stop_when_feasible=elastic)
    # Box bounds keep the search among gains a vehicle could fly: a change of at most the
    # largest baseline gain (or 1) per entry.
    reach = max(1.0, float(np.max(np.abs(D0 if form == "paper" else K_ref))))
    bounds: list[tuple[float, float | None]] = [(-reach, reach)] * size
    objective: Callable[[np.ndarray], tuple[float, np.ndarray]] = _change
    start, constraints = theta0, margins.constraints(exact)
    if elastic:  # z = (theta, t), started feasible: t = the worst scaled risk violation
        start = np.r_[theta0, max(0.0, -float(np.min(margins.risk(theta0))))]
        bounds, objective = [*bounds, (-1.0, None)], _worst
        constraints = margins.elastic_constraints(exact)
    margins.risks.deadline = deadline
    final: np.ndarray | None = None  # SLSQP's last iterate, unless the deadline cut it short
    try:
        outcome = minimize(
            objective,
            start,
            jac=True,
            method="SLSQP",
            bounds=bounds,
            constraints=constraints,
            callback=watch,
            options={"maxiter": max_iterations, "ftol": 1e-8},
        )
        final, iterations = outcome.x[:size], int(outcome.nit)
        message = watch.stop_reason or str(outcome.message)
    except OutOfTimeError:
        iterations, message = watch.iterations, "time budget spent"
    except (FloatingPointError, np.linalg.LinAlgError) as error:
        return theta0, 0, f"optimiser diverged ({error})"
    finally:
        margins.risks.deadline = None
    if final is not None and margins.feasible(final):
        theta = final
    else:
        # Never hand back a wild infeasible iterate: the best feasible one, else the admissible
        # one closest to feasibility (the start if none came closer).
        least = watch.least
        if watch.best is not None:
            theta, note = watch.best, "best feasible iterate"
        elif (
            final is not None and margins.admissible(final) and margins.violation(final) <= least[0]
        ):
            theta, note = final, "least-violating iterate"
        elif least[1] is theta0:
            theta, note = theta0, "no feasible iterate"
        else:
            theta, note = least[1], "no feasible iterate; least-violating one"
        message = f"{message}; {note} returned"
    return theta, iterations, ("feasibility search: " if elastic else "") + message


def _change(theta: np.ndarray) -> tuple[float, np.ndarray]:
    """The objective of the minimal change: ``||theta||^2 / 2`` and its gradient."""
    return 0.5 * float(theta @ theta), theta


def _worst(z: np.ndarray) -> tuple[float, np.ndarray]:
    """The elastic objective: ``t``, the last of ``z = (theta, t)``."""
    gradient = np.zeros_like(z)
    gradient[-1] = 1.0
    return float(z[-1]), gradient


class _Watch:
    """SLSQP's per-iteration callback: records the best feasible and the least-violating
    admissible iterates, and stops a stalled search, one past its deadline, or (with
    ``stop_when_feasible``) one that has found a feasible iterate."""

    def __init__(
        self,
        margins: Margins,
        theta0: np.ndarray,
        deadline: float | None,
        stop_when_feasible: bool = False,
    ) -> None:
        self.margins, self.deadline, self.stop_when_feasible = margins, deadline, stop_when_feasible
        self.size = theta0.size
        self.best: np.ndarray | None = None
        self.least = (margins.violation(theta0), theta0)
        self.record, self.since, self.iterations, self.stop_reason = (False, np.inf), 0, 0, ""

    def __call__(self, intermediate_result: OptimizeResult) -> None:
        margins, x = self.margins, intermediate_result.x[: self.size]
        self.iterations += 1
        if margins.feasible(x) and (self.best is None or x @ x < self.best @ self.best):
            self.best = x.copy()
            if self.stop_when_feasible:
                self.stop_reason = "feasible iterate found"
                raise StopIteration
        if self.best is None and margins.violation(x) < self.least[0] and margins.admissible(x):
            self.least = (margins.violation(x), x.copy())
        found = self.best is not None
        measure = float(self.best @ self.best) if self.best is not None else margins.violation(x)
        if found != self.record[0] or measure < (1 - MIN_PROGRESS) * self.record[1]:
            self.record, self.since = (found, measure), 0
        else:
            self.since += 1
        if self.since >= STALL_ITERATIONS:
            goal = "a smaller feasible change" if found else "feasibility"
            self.stop_reason = f"no progress towards {goal} in {STALL_ITERATIONS} iterations"
            raise StopIteration
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.stop_reason = "time budget spent"
            raise StopIteration

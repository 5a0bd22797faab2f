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

Jacobians are exact: footprints are differentiated in forward mode along the parameter
directions (:func:`prreach_gcs.engine.reach.reach_tangents`), step risks in reverse mode with
respect to the footprint vertices (:mod:`prreach_gcs.engine.risk`), and the two are contracted.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import eig
from scipy.optimize import OptimizeResult, minimize

from prreach_gcs.engine.dynamics import N_INPUTS, N_STATES, LinearModel
from prreach_gcs.engine.errors import ArgumentError, GeometryError, InfeasibleError, check_matrix
from prreach_gcs.engine.evaluation import ROUNDING, GainEvaluation, evaluate_gain, in_domain
from prreach_gcs.engine.polygon import DifferentiableIntegrand
from prreach_gcs.engine.reach import Conops, footprints, reach_operators, reach_tangents
from prreach_gcs.engine.risk import step_risk_with_gradient

__all__ = ["DEFAULT_DECAY_RATE_PER_S", "Form", "GainSolution", "solve_prr"]

Form = Literal["k", "paper"]

# Required closed-loop decay: every mode of D must shrink at least this fast (1/s), i.e.
# spectral_radius(D) <= exp(-rate * dt).  Schur stability with a margin, so a solution on the
# boundary is not "stable" by rounding.
DEFAULT_DECAY_RATE_PER_S = 0.1
# Steps the gains can move are solved against r_k - margin, so the re-check with the flown
# gains passes despite SLSQP's own tolerance; steps they cannot move get no margin (it would
# make them infeasible).  Relative to the thresholds' scale.
CONSTRAINT_MARGIN = 1e-6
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
    stable: bool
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
                f"closed loop not stable enough (spectral radius {self.result.spectral_radius:.6f})"
            )
        if not self.within_domain:
            parts.append("footprints leave the surrogate's fit domain, where it means nothing")
        return "; ".join(parts) + f" (optimiser: {self.optimizer_message})"


class _Objective:
    """Step risks and their Jacobian for a parameter vector, cached for SLSQP's paired calls."""

    def __init__(
        self,
        model: LinearModel,
        conops: Conops,
        integrand: DifferentiableIntegrand,
        D0: np.ndarray,
        directions: np.ndarray,
    ) -> None:
        self.model, self.conops, self.integrand = model, conops, integrand
        self.D0 = D0
        self.directions = directions  # (p, n, n): dD / d theta_i
        self.evaluations = 0
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray, bool]] = {}

    def closed_loop(self, theta: np.ndarray) -> np.ndarray:
        return self.D0 + np.tensordot(theta, self.directions, axes=1)

    def risks(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._cached(theta)[:2]

    def in_domain(self, theta: np.ndarray) -> bool:
        """Whether every footprint lies where the integrand is valid (see :func:`in_domain`)."""
        return self._cached(theta)[2]

    def _cached(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        key = theta.tobytes()
        if key not in self._cache:
            if len(self._cache) >= 4:  # SLSQP revisits the last few points only
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = self._evaluate(theta)
        return self._cache[key]

    def _evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        self.evaluations += 1
        conops, Bw = self.conops, self.model.Bw
        D = self.closed_loop(theta)
        ops = reach_operators(D, Bw, conops)
        failure = (
            np.ones(conops.horizon),
            np.zeros((conops.horizon, self.directions.shape[0])),
            False,
        )
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                fp = footprints(ops, conops)
                p, grad = step_risk_with_gradient(fp, self.integrand)
        except GeometryError:
            # A trial step so unstable that its reach sets overflow (or collapse): score it as
            # certain failure, p = 1 at every step, so the line search backs off.
            return failure
        if not np.all(np.isfinite(p)):  # footprints so large the polynomial overflows
            return failure
        inside = in_domain(fp, self.integrand)
        dM, d_gamma = reach_tangents(D, self.directions, Bw, ops, conops.period_steps)
        X0, W = conops.initial_set, conops.disturbance
        g0 = X0.n_generators
        # p_k depends on M_k through X0's generators and centre ...
        Y = grad.generators[:, :, :g0] @ X0.generators.T + grad.center[:, :, None] * X0.center
        jac = np.einsum("kab,kiab->ki", Y, dM[1:])
        if W is not None and W.n_generators:
            # ... and on H_l = M_l Gamma (l < k) through the gusts' generators and centres.
            T, gw = conops.horizon, W.n_generators
            blocks = grad.generators[:, :, g0:].reshape(T, 2, T, gw).transpose(0, 2, 1, 3)
            Yw = blocks @ W.generators.T + grad.center[:, None, :, None] * W.center
            # Step k (index k - 1) has seen the gusts of steps l < k only; the rest is padding.
            Yw *= np.tril(np.ones((T, T)))[:, :, None, None]
            dH = dM[:T] @ ops.gamma + ops.M[:T, None] @ d_gamma
            jac += np.einsum("klab,liab->ki", Yw, dH)
        return (p, jac, inside) if np.all(np.isfinite(jac)) else failure


class _Stability:
    """A smooth upper bound on the spectral radius of ``D(theta)`` and its gradient.

    The spectral radius is not differentiable where the largest-modulus eigenvalue changes,
    and constraining every modulus instead gives SLSQP duplicate rows for each conjugate pair:
    either way a search with a binding stability margin zigzags along the boundary.  The
    log-sum-exp of the moduli is smooth, at most ``log(n) / SHARPNESS`` above the largest one
    (2.5e-4 for 12 states, a quarter of the default margin) and needs one eigendecomposition
    per iterate, cached for SLSQP's paired value and Jacobian calls.
    ``d lambda = u^H dD v / (u^H v)`` for a simple eigenvalue.
    """

    SHARPNESS = 1e4

    def __init__(self, objective: _Objective) -> None:
        self.objective = objective
        self._key = b""
        self._value = (0.0, np.zeros(0), 0.0)

    def __call__(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """The bound and its gradient."""
        return self._cached(theta)[:2]

    def radius(self, theta: np.ndarray) -> float:
        """The spectral radius itself, from the same eigendecomposition."""
        return self._cached(theta)[2]

    def _cached(self, theta: np.ndarray) -> tuple[float, np.ndarray, float]:
        key = theta.tobytes()
        if key != self._key:
            self._key, self._value = key, self._evaluate(theta)
        return self._value

    def _evaluate(self, theta: np.ndarray) -> tuple[float, np.ndarray, float]:
        D, directions = self.objective.closed_loop(theta), self.objective.directions
        values, left, right = eig(D, left=True, right=True)
        moduli = np.abs(values)
        scale = np.einsum("ai,ai->i", left.conj(), right)
        d_lambda = np.einsum("ai,pab,bi->ip", left.conj(), directions, right) / scale[:, None]
        d_moduli = np.real(np.conj(values)[:, None] * d_lambda)
        d_moduli /= np.maximum(moduli, 1e-300)[:, None]
        top = float(moduli.max())
        weights = np.exp(self.SHARPNESS * (moduli - top))
        total = float(weights.sum())
        return top + np.log(total) / self.SHARPNESS, (weights / total) @ d_moduli, top


def _parametrisation(
    form: Form, model: LinearModel, K_ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``D0`` and the directions ``dD/dtheta`` of the chosen form."""
    D0 = model.A - model.B @ K_ref
    n, m = N_STATES, N_INPUTS
    if form == "k":
        # theta = vec(K' - K_ref), row-major: dD/dK'_{ab} = -B[:, a] e_b^T.
        directions = -np.einsum("ia,bj->abij", model.B, np.eye(n)).reshape(m * n, n, n)
    elif form == "paper":
        directions = np.eye(n * n).reshape(n * n, n, n)
    else:
        raise ArgumentError(f"unknown optimisation form {form!r}; choose 'k' or 'paper'")
    return D0, directions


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
        whether it holds.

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
    rho_max = float(np.exp(-decay_rate_per_s * model.dt)) if model.dt else 1.0
    D0, directions = _parametrisation(form, model, K_ref)
    objective = _Objective(model, conops, integrand, D0, directions)
    baseline = evaluate_gain(model, conops, K_ref, integrand)
    if cap_at_baseline:
        thresholds = np.minimum(thresholds, baseline.step_risk)
    active = slice(reaction_steps, None)
    scale = max(float(np.max(np.abs(thresholds))), float(np.max(np.abs(baseline.step_risk))), 1e-12)
    tolerance = ROUNDING * scale
    # "Can move": a unit gain change shifts the step's risk by more than rounding.
    movable = (
        np.abs(objective.risks(np.zeros(directions.shape[0]))[1][active]).max(axis=1) > tolerance
    )
    bound = thresholds[active] - np.where(movable, CONSTRAINT_MARGIN * scale, 0.0)

    def risk_margin(theta: np.ndarray) -> np.ndarray:
        return (bound - objective.risks(theta)[0][active]) / scale

    def risk_margin_jac(theta: np.ndarray) -> np.ndarray:
        return -objective.risks(theta)[1][active] / scale

    stability = _Stability(objective)

    def stability_margin(theta: np.ndarray) -> np.ndarray:
        return np.array([rho_max - stability(theta)[0]])

    def stability_margin_jac(theta: np.ndarray) -> np.ndarray:
        return -stability(theta)[1][None, :]

    def violation(theta: np.ndarray) -> float:
        """How far the optimiser's own constraints are from holding (0 when they hold)."""
        return max(0.0, -float(np.min(risk_margin(theta))), -stability_margin(theta)[0])

    def feasible(theta: np.ndarray) -> bool:
        """What the result will be judged by: every threshold met, Schur-stable."""
        risks_hold = np.all(objective.risks(theta)[0][active] <= thresholds[active] + tolerance)
        return bool(risks_hold and stability.radius(theta) < 1.0 and objective.in_domain(theta))

    theta0 = np.zeros(directions.shape[0])
    if K_start is not None and form == "k":
        theta0 = (check_matrix("K_start", K_start, (N_INPUTS, N_STATES)) - K_ref).ravel()
    if feasible(theta0) and not theta0.any():
        theta, iterations, message = theta0, 0, "initial gains already satisfy every constraint"
    else:
        constraints: list[dict] = [
            {"type": "ineq", "fun": risk_margin},
            {"type": "ineq", "fun": stability_margin},
        ]
        if gradients == "exact":
            constraints[0]["jac"] = risk_margin_jac
            constraints[1]["jac"] = stability_margin_jac
        theta, iterations, message = _search(
            theta0,
            constraints,
            feasible,
            violation,
            lambda theta: stability.radius(theta) < 1.0 and objective.in_domain(theta),
            form,
            D0,
            K_ref,
            max_iterations,
            None if time_budget_s is None else started + time_budget_s,
        )

    D = objective.closed_loop(theta)
    K = (
        K_ref + theta.reshape(N_INPUTS, N_STATES)
        if form == "k"
        else np.linalg.pinv(model.B) @ (model.A - D)
    )
    result = evaluate_gain(model, conops, K, integrand)
    violation = float(np.max((result.step_risk - thresholds)[active]))
    return GainSolution(
        form=form,
        K=K,
        K_ref=K_ref,
        thresholds=thresholds,
        baseline=baseline,
        result=result,
        constraints_hold=bool(violation <= tolerance),
        stable=bool(result.spectral_radius < 1.0),
        solve_time_s=time.perf_counter() - started,
        iterations=iterations,
        evaluations=objective.evaluations,
        optimizer_message=message,
        worst_violation=violation,
        reaction_steps=reaction_steps,
        within_domain=in_domain(result.footprints, integrand),
    )


def _search(
    theta0: np.ndarray,
    constraints: list[dict],
    feasible: Callable[[np.ndarray], bool],
    violation: Callable[[np.ndarray], float],
    admissible: Callable[[np.ndarray], bool],
    form: Form,
    D0: np.ndarray,
    K_ref: np.ndarray,
    max_iterations: int,
    deadline: float | None,
) -> tuple[np.ndarray, int, str]:
    """SLSQP from ``theta0``; returns the final iterate, or the best feasible one seen if the
    final one is not feasible (e.g. when the deadline or a stall stopped the search), else the
    admissible (stable, inside the integrand's domain) iterate that came closest to feasibility
    (least violating), else ``theta0``."""
    best: list[np.ndarray] = []
    least = (violation(theta0), theta0)
    record, since, stop_reason = (False, np.inf), 0, ""

    def watch(intermediate_result: OptimizeResult) -> None:
        nonlocal record, since, stop_reason, least
        x = intermediate_result.x
        if feasible(x) and (not best or x @ x < best[0] @ best[0]):
            best[:] = [x.copy()]
        if not best and violation(x) < least[0] and admissible(x):
            least = (violation(x), x.copy())
        found = bool(best)
        measure = float(best[0] @ best[0]) if found else violation(x)
        if found != record[0] or measure < (1 - MIN_PROGRESS) * record[1]:
            record, since = (found, measure), 0
        else:
            since += 1
        if since >= STALL_ITERATIONS:
            goal = "a smaller feasible change" if found else "feasibility"
            stop_reason = f"no progress towards {goal} in {STALL_ITERATIONS} iterations"
            raise StopIteration
        if deadline is not None and time.perf_counter() > deadline:
            stop_reason = "time budget spent"
            raise StopIteration

    # Box bounds keep the search among gains a vehicle could fly: a change of at most the
    # largest baseline gain (or 1) per entry.
    reach = max(1.0, float(np.max(np.abs(D0 if form == "paper" else K_ref))))
    try:
        outcome = minimize(
            lambda th: (0.5 * float(th @ th), th),
            theta0,
            jac=True,
            method="SLSQP",
            bounds=[(-reach, reach)] * theta0.size,
            constraints=constraints,
            callback=watch,
            options={"maxiter": max_iterations, "ftol": 1e-8},
        )
    except (FloatingPointError, np.linalg.LinAlgError) as error:
        return theta0, 0, f"optimiser diverged ({error})"
    theta, message = outcome.x, stop_reason or str(outcome.message)
    if not feasible(theta):
        # Never hand back a wild infeasible iterate: the best feasible one, else the admissible
        # one closest to feasibility (the start if none came closer).
        if best:
            theta, note = best[0], "best feasible iterate"
        elif admissible(theta) and violation(theta) <= least[0]:
            theta, note = theta, "least-violating iterate"
        elif least[1] is theta0:
            theta, note = theta0, "no feasible iterate"
        else:
            theta, note = least[1], "no feasible iterate; least-violating one"
        message = f"{message}; {note} returned"
    return theta, int(outcome.nit), message

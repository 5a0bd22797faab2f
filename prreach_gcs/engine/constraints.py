"""The PRR optimiser's constraints: step risks and closed-loop stability, with exact Jacobians.

Both are functions of the optimiser's parameters ``theta`` through the closed loop
``D(theta) = D0 + sum_i theta_i dD_i``.  Every direction ``dD_i`` of either form is an outer
product (:class:`Directions`), which keeps the derivatives cheap: the footprints' tangents have
a closed form in the powers of ``D`` (:func:`prreach_gcs.engine.reach.reach_tangents`) and an
eigenvalue's derivative is a product of two projections.

SLSQP asks for values at every line-search trial and for Jacobians only at the iterates it
accepts, so values and Jacobians are computed separately, each cached for its paired calls,
and a Jacobian reuses its iterate's reach operators and footprints.  :class:`Margins` puts
both in the scaled ``>= 0`` form SLSQP takes, plain or elastic.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.linalg import eig

from prreach_gcs.engine.dynamics import LinearModel, is_stable
from prreach_gcs.engine.errors import ArgumentError, GeometryError
from prreach_gcs.engine.evaluation import ROUNDING, in_domain
from prreach_gcs.engine.polygon import DifferentiableIntegrand
from prreach_gcs.engine.reach import (
    Conops,
    Footprints,
    ReachOperators,
    footprints,
    reach_operators,
    reach_tangents,
)
from prreach_gcs.engine.risk import StepRiskParts, step_risk_parts, step_risk_with_gradient

__all__ = [
    "CONSTRAINT_MARGIN",
    "Directions",
    "Form",
    "Margins",
    "OutOfTimeError",
    "StabilityBound",
    "StepRisks",
    "parametrisation",
]

Form = Literal["k", "paper"]
# Steps the gains can move are solved against r_k - margin, so the re-check with the flown
# gains passes despite SLSQP's own tolerance; steps they cannot move get no margin (it would
# make them infeasible).  Relative to the thresholds' scale.
CONSTRAINT_MARGIN = 1e-6


class OutOfTimeError(Exception):
    """Raised by a constraint evaluation asked for after the solve's deadline."""


@dataclass(frozen=True)
class Directions:
    """``dD/dtheta`` for ``theta`` indexed ``(a, b)`` row-major: ``outer(left[a], right[b])``."""

    left: np.ndarray  # (m, n)
    right: np.ndarray  # (r, n)

    @property
    def count(self) -> int:
        return self.left.shape[0] * self.right.shape[0]

    def closed_loop(self, D0: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``D0 + sum_ab theta_ab outer(left[a], right[b])``."""
        shaped = theta.reshape(self.left.shape[0], self.right.shape[0])
        return D0 + self.left.T @ shaped @ self.right

    def tensor(self) -> np.ndarray:
        """The directions as matrices ``(p, n, n)``."""
        n = self.left.shape[1]
        return np.einsum("ai,bj->abij", self.left, self.right).reshape(self.count, n, n)


def parametrisation(
    form: Form, model: LinearModel, K_ref: np.ndarray
) -> tuple[np.ndarray, Directions]:
    """``D0`` and the directions of the chosen form."""
    D0 = model.A - model.B @ K_ref
    n = D0.shape[0]
    if form == "k":  # theta = vec(K' - K_ref): dD/dK'_ab = -B[:, a] e_b^T
        return D0, Directions(left=-model.B.T, right=np.eye(n))
    if form == "paper":  # theta = vec(D - D0): dD/dD_ij = e_i e_j^T
        return D0, Directions(left=np.eye(n), right=np.eye(n))
    raise ArgumentError(f"unknown optimisation form {form!r}; choose 'k' or 'paper'")


@dataclass
class _Point:
    """What one parameter vector's step risks need, kept for its Jacobian."""

    risks: np.ndarray
    inside: bool
    D: np.ndarray | None = None  # None: the point failed (p = 1 at every step)
    ops: ReachOperators | None = None
    prints: Footprints | None = None
    parts: StepRiskParts | None = field(default=None, repr=False)  # the risks' polygons
    jacobian: np.ndarray | None = field(default=None, repr=False)


class StepRisks:
    """Step risks ``p_k(theta)`` and their Jacobian, cached for SLSQP's paired calls.

    ``deadline`` (a :func:`time.perf_counter` time): a new point or Jacobian that would not be
    done by then (judged by the last one's cost) raises :class:`OutOfTimeError`, so that an
    anytime solve stops inside a line search, not after it.
    """

    CACHED_POINTS = 4  # SLSQP revisits the last few points only

    def __init__(
        self,
        model: LinearModel,
        conops: Conops,
        integrand: DifferentiableIntegrand,
        D0: np.ndarray,
        directions: Directions,
        deadline: float | None = None,
    ) -> None:
        self.model, self.conops, self.integrand = model, conops, integrand
        self.D0, self.directions, self.deadline = D0, directions, deadline
        self.evaluations = 0  # points whose risks were computed
        self._cache: dict[bytes, _Point] = {}
        self._cost_s = {"value": 0.0, "jacobian": 0.0}  # the last one's wall time

    def closed_loop(self, theta: np.ndarray) -> np.ndarray:
        return self.directions.closed_loop(self.D0, theta)

    def values(self, theta: np.ndarray) -> np.ndarray:
        return self._point(theta).risks

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        point = self._point(theta)
        if point.jacobian is None:
            started = self._check_deadline("jacobian")
            point.jacobian = self._jacobian(point)
            self._cost_s["jacobian"] = time.perf_counter() - started
        return point.jacobian

    def seed(self, prints: Footprints, risks: np.ndarray) -> None:
        """Take the reference gains' (``theta = 0``) footprints and risks, already computed
        from the same closed loop ``D0``, instead of computing them again."""
        ops = reach_operators(self.D0, self.model.Bw, self.conops)
        point = _Point(risks, in_domain(prints, self.integrand), self.D0, ops, prints)
        self._cache[np.zeros(self.directions.count).tobytes()] = point

    def risks(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values and Jacobian together."""
        return self.values(theta), self.jacobian(theta)

    def in_domain(self, theta: np.ndarray) -> bool:
        """Whether every footprint lies where the integrand is valid (see :func:`in_domain`)."""
        return self._point(theta).inside

    def _point(self, theta: np.ndarray) -> _Point:
        key = theta.tobytes()
        point = self._cache.get(key)
        if point is None:
            started = self._check_deadline("value")
            if len(self._cache) >= self.CACHED_POINTS:
                self._cache.pop(next(iter(self._cache)))
            point = self._cache[key] = self._evaluate(theta)
            self._cost_s["value"] = time.perf_counter() - started
        return point

    def _check_deadline(self, work: str) -> float:
        """The time now, unless ``work`` would end past the deadline."""
        now = time.perf_counter()
        if self.deadline is not None and now + self._cost_s[work] > self.deadline:
            raise OutOfTimeError
        return now

    def _failure(self) -> _Point:
        # A trial step so unstable that its reach sets overflow (or collapse): scored as
        # certain failure, p = 1 at every step, so the line search backs off.
        return _Point(risks=np.ones(self.conops.horizon), inside=False)

    def _evaluate(self, theta: np.ndarray) -> _Point:
        self.evaluations += 1
        D = self.closed_loop(theta)
        ops = reach_operators(D, self.model.Bw, self.conops)
        if ops.diverged:
            return self._failure()
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                prints = footprints(ops, self.conops)
                p, parts = step_risk_parts(prints, self.integrand)
        except GeometryError:
            return self._failure()
        if not np.all(np.isfinite(p)):  # footprints so large the polynomial overflows
            return self._failure()
        return _Point(p, in_domain(prints, self.integrand), D, ops, prints, parts)

    def _jacobian(self, point: _Point) -> np.ndarray:
        zero = np.zeros((self.conops.horizon, self.directions.count))
        if point.D is None or point.ops is None or point.prints is None:
            return zero
        conops, Bw, ops = self.conops, self.model.Bw, point.ops
        parts = None if point.parts is None else (point.risks, point.parts)
        with np.errstate(over="ignore", invalid="ignore"):
            _, grad = step_risk_with_gradient(point.prints, self.integrand, parts)
        left, right = self.directions.left, self.directions.right
        dM, d_gamma = reach_tangents(point.D, left, right, Bw, ops, conops.period_steps)
        X0, W = conops.initial_set, conops.disturbance
        g0 = X0.n_generators
        # p_k depends on M_k through X0's generators and centre ...
        Y = grad.generators[:, :, :g0] @ X0.generators.T + grad.center[:, :, None] * X0.center
        jac = np.einsum("kab,kiab->ki", Y, dM[1:])
        if W is not None and W.n_generators:
            # ... and on H_l = M_l Gamma (l < k) through the gusts' generators and centres.
            # Every product below is one matrix product over flattened indices: numpy would
            # otherwise loop over T^2 or T p small matrices.
            T, gw, n, p = conops.horizon, W.n_generators, ops.phi.shape[0], jac.shape[1]
            q = W.dim
            blocks = grad.generators[:, :, g0:].reshape(T, 2, T, gw).transpose(0, 2, 1, 3)
            Yw = (blocks.reshape(-1, gw) @ W.generators.T).reshape(T, T, 2, q)
            Yw += grad.center[:, None, :, None] * W.center
            # Step k (index k - 1) has seen the gusts of steps l < k only; the rest is padding.
            Yw *= np.tril(np.ones((T, T)))[:, :, None, None]
            dH = (dM[:T].reshape(-1, n) @ ops.gamma).reshape(T, p, 2, q)  # dM_l Gamma
            M_dgamma = ops.M[:T].reshape(2 * T, n) @ d_gamma.transpose(1, 0, 2).reshape(n, -1)
            dH += M_dgamma.reshape(T, 2, p, q).transpose(0, 2, 1, 3)  # M_l dGamma
            jac += Yw.reshape(T, -1) @ dH.transpose(0, 2, 3, 1).reshape(-1, p)
        return jac if np.all(np.isfinite(jac)) else zero


class StabilityBound:
    """A smooth upper bound on the spectral radius of ``D(theta)`` and its gradient.

    The spectral radius is not differentiable where the largest-modulus eigenvalue changes,
    and constraining every modulus instead gives SLSQP duplicate rows for each conjugate pair:
    either way a search with a binding stability margin zigzags along the boundary.  The
    log-sum-exp of the moduli is smooth, at most ``log(n) / SHARPNESS`` above the largest one
    (2.5e-4 for 12 states, a quarter of the default margin) and needs one eigendecomposition
    per iterate, cached for SLSQP's paired value and Jacobian calls.
    ``d lambda = u^H dD v / (u^H v)`` for a simple eigenvalue; with ``dD = outer(l, r)`` that
    is ``(u^H l) (r . v) / (u^H v)``.
    """

    SHARPNESS = 1e4

    def __init__(self, risks: StepRisks) -> None:
        self.risks = risks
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
        directions = self.risks.directions
        values, left, right = eig(self.risks.closed_loop(theta), left=True, right=True)
        moduli = np.abs(values)
        scale = np.einsum("ai,ai->i", left.conj(), right)
        u_l = directions.left @ left.conj()  # (m, n_eig): u_i^H l_a
        r_v = directions.right @ right  # (r, n_eig): r_b . v_i
        d_lambda = (u_l[:, None, :] * r_v[None, :, :]).reshape(directions.count, -1)
        d_lambda = d_lambda.T / scale[:, None]
        d_moduli = np.real(np.conj(values)[:, None] * d_lambda)
        d_moduli /= np.maximum(moduli, 1e-300)[:, None]
        top = float(moduli.max())
        weights = np.exp(self.SHARPNESS * (moduli - top))
        total = float(weights.sum())
        return top + np.log(total) / self.SHARPNESS, (weights / total) @ d_moduli, top


class Margins:
    """The optimiser's constraints as SLSQP sees them (``>= 0`` when they hold), scaled."""

    def __init__(
        self,
        risks: StepRisks,
        stability: StabilityBound,
        thresholds: np.ndarray,
        active: slice,
        scale: float,
        rho_max: float,
    ) -> None:
        self.risks, self.stability, self.thresholds = risks, stability, thresholds
        self.active, self.scale, self.rho_max = active, scale, rho_max
        self.tolerance = ROUNDING * scale
        # "Can move": a unit gain change shifts the step's risk by more than rounding.
        slope = np.abs(risks.jacobian(np.zeros(risks.directions.count))[active]).max(axis=1)
        margin = np.where(slope > self.tolerance, CONSTRAINT_MARGIN * scale, 0.0)
        self.bound = thresholds[active] - margin

    def risk(self, theta: np.ndarray) -> np.ndarray:
        return (self.bound - self.risks.values(theta)[self.active]) / self.scale

    def risk_jacobian(self, theta: np.ndarray) -> np.ndarray:
        return -self.risks.jacobian(theta)[self.active] / self.scale

    def stable(self, theta: np.ndarray) -> np.ndarray:
        return np.array([self.rho_max - self.stability(theta)[0]])

    def stable_jacobian(self, theta: np.ndarray) -> np.ndarray:
        return -self.stability(theta)[1][None, :]

    def constraints(self, exact: bool) -> list[dict[str, Any]]:
        risk: dict[str, Any] = {"type": "ineq", "fun": self.risk}
        stable: dict[str, Any] = {"type": "ineq", "fun": self.stable}
        if exact:
            risk["jac"], stable["jac"] = self.risk_jacobian, self.stable_jacobian
        return [risk, stable]

    def elastic_constraints(self, exact: bool) -> list[dict[str, Any]]:
        """The same over ``z = (theta, t)``, each risk margin relaxed by ``t``."""
        risk: dict[str, Any] = {"type": "ineq", "fun": lambda z: self.risk(z[:-1]) + z[-1]}
        stable: dict[str, Any] = {"type": "ineq", "fun": lambda z: self.stable(z[:-1])}
        if exact:
            risk["jac"] = lambda z: np.column_stack(
                [self.risk_jacobian(z[:-1]), np.ones(self.bound.size)]
            )
            stable["jac"] = lambda z: np.column_stack([self.stable_jacobian(z[:-1]), [0.0]])
        return [risk, stable]

    def violation(self, theta: np.ndarray) -> float:
        """How far the optimiser's own constraints are from holding (0 when they hold)."""
        return max(0.0, -float(np.min(self.risk(theta))), -self.stable(theta)[0])

    def admissible(self, theta: np.ndarray) -> bool:
        """Stable (within ``rho_max``) and inside the integrand's domain: an iterate that may
        be handed back."""
        stable = is_stable(self.stability.radius(theta), self.rho_max)
        return stable and self.risks.in_domain(theta)

    def feasible(self, theta: np.ndarray) -> bool:
        """What the result will be judged by: every threshold met, stable."""
        p = self.risks.values(theta)[self.active]
        risks_hold = np.all(p <= self.thresholds[self.active] + self.tolerance)
        return bool(risks_hold and self.admissible(theta))

"""Reach sets of the closed loop and their (x, y) footprints.

Closed loop ``x+ = D x + B_w w`` with ``D = A - B K`` at the model rate (100 Hz).  Risk is
evaluated every ``N`` model steps (the *risk period*): one risk step maps the state by
``Phi = D^N``.  A wind gust is held for one risk period, so a risk step adds
``Gamma w`` with ``Gamma = sum_{i<N} D^i B_w`` and ``w`` in the zonotope ``W``.  The reach set
at risk step ``k`` is then exactly

    Z(k) = Phi^k X0 (+) sum_{l<k} Phi^l Gamma W,

and its footprint (the projection on (x, y), shifted by the reference position of step ``k``)
is a 2-D zonotope with ``g_0 + k g_w`` generators, computed without any approximation:
``M_k = P Phi^k`` maps ``X0``'s generators, ``H_l = M_l Gamma`` maps ``W``'s.

Tangents along the optimiser's parameters (outer-product directions ``dD``) have a closed form
in the powers of ``D`` (:func:`reach_tangents`): exact Jacobians of the footprints in forward
mode.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from prreach_gcs.engine.dynamics import N_DISTURBANCES, N_STATES
from prreach_gcs.engine.errors import (
    ArgumentError,
    DimensionError,
    GeometryError,
    check_matrix,
)
from prreach_gcs.engine.zonotope import Zonotope

__all__ = [
    "MAX_HORIZON",
    "Conops",
    "Footprints",
    "ReachOperators",
    "check_footprint_areas",
    "footprint_centers",
    "footprints",
    "reach_operators",
    "reach_sets",
    "reach_tangents",
]

# Footprints of a T-step window hold ~T^2 gust generators (T = 500: ~25 MB with wind).
MAX_HORIZON = 500
XY = np.zeros((2, N_STATES))
XY[0, 0] = XY[1, 1] = 1.0


@dataclass(frozen=True)
class Conops:
    """One risk problem: where the vehicle starts, how long, and what it is tracking.

    States are tracking errors ``x - x_ref``; ``reference_xy[k]`` is the world (x, y) of the
    reference at risk step ``k`` (constant and equal to the target for the paper's regulation
    CONOPS), so a footprint in world coordinates is the error footprint shifted by it.
    """

    initial_set: Zonotope
    horizon: int
    period_steps: int
    reference_xy: np.ndarray
    target_xy: np.ndarray
    disturbance: Zonotope | None = None

    def __post_init__(self) -> None:
        if self.initial_set.dim != N_STATES:
            raise DimensionError(
                f"initial set must be {N_STATES}-dimensional, got {self.initial_set.dim}"
            )
        if self.disturbance is not None and self.disturbance.dim != N_DISTURBANCES:
            raise DimensionError(
                f"disturbance set must be {N_DISTURBANCES}-dimensional, got {self.disturbance.dim}"
            )
        if self.horizon < 1 or self.period_steps < 1:
            raise ArgumentError(
                f"horizon ({self.horizon}) and period_steps ({self.period_steps}) must be >= 1"
            )
        if self.horizon > MAX_HORIZON:
            raise ArgumentError(
                f"horizon {self.horizon} is over the limit of {MAX_HORIZON} risk steps (a "
                "window's footprints hold T^2 generators; split a long flight into windows)"
            )
        ref = check_matrix("reference_xy", self.reference_xy, (self.horizon + 1, 2))
        object.__setattr__(self, "reference_xy", ref)
        object.__setattr__(self, "target_xy", check_matrix("target_xy", self.target_xy, (2,)))

    @classmethod
    def regulation(
        cls,
        initial_set_world: Zonotope,
        target_xy: np.ndarray,
        horizon: int,
        period_steps: int,
        disturbance: Zonotope | None = None,
    ) -> Conops:
        """Fly from a set of world states to a fixed target (the paper's CONOPS)."""
        target = np.asarray(target_xy, dtype=float)
        offset = np.zeros(N_STATES)
        offset[:2] = target
        return cls(
            initial_set=initial_set_world.translate(-offset),
            horizon=horizon,
            period_steps=period_steps,
            reference_xy=np.tile(target, (horizon + 1, 1)),
            target_xy=target,
            disturbance=disturbance,
        )

    def calm(self) -> Conops:
        """The same CONOPS without the disturbance (the nominal flight of the thresholds)."""
        return replace(self, disturbance=None)

    def prefix(self, steps: int) -> Conops:
        """The first ``steps`` risk steps (``1 <= steps <= horizon``)."""
        return replace(self, horizon=steps, reference_xy=self.reference_xy[: steps + 1])

    def remaining(self, start_step: int, initial_set: Zonotope) -> Conops:
        """The CONOPS from risk step ``start_step`` on, from a new (error) initial set."""
        if not 0 <= start_step < self.horizon:
            raise ArgumentError(
                f"online start step must be in [0, {self.horizon - 1}], got {start_step}"
            )
        return Conops(
            initial_set=initial_set,
            horizon=self.horizon - start_step,
            period_steps=self.period_steps,
            reference_xy=self.reference_xy[start_step:],
            target_xy=self.target_xy,
            disturbance=self.disturbance,
        )


@dataclass
class ReachOperators:
    """``M_k = P Phi^k`` for ``k = 0..T`` and ``Gamma`` for one closed-loop matrix ``D``."""

    phi: np.ndarray  # (n, n)
    gamma: np.ndarray  # (n, q)
    M: np.ndarray  # (T + 1, 2, n)

    @property
    def diverged(self) -> bool:
        """Whether the closed loop grows past floating point within the horizon (a trial
        gain far outside stability, as a line search may try): the operators then hold inf
        or NaN, and no footprint or risk made from them means anything."""
        return not (np.isfinite(self.M).all() and np.isfinite(self.gamma).all())


def _risk_step_maps(D: np.ndarray, Bw: np.ndarray, period: int) -> tuple[np.ndarray, np.ndarray]:
    power = np.eye(D.shape[0])
    gamma = np.zeros_like(Bw)
    for _ in range(period):
        gamma = gamma + power @ Bw
        power = D @ power
    return power, gamma


def reach_operators(D: np.ndarray, Bw: np.ndarray, conops: Conops) -> ReachOperators:
    """``Phi``, ``Gamma`` and ``M_k`` of closed loop ``D``; for a ``D`` so unstable that
    ``Phi^k`` overflows within the horizon they hold inf or NaN, without a floating-point
    warning (:attr:`ReachOperators.diverged`: the caller decides what that means)."""
    D = check_matrix("closed-loop matrix D", D, (N_STATES, N_STATES))
    with np.errstate(over="ignore", invalid="ignore"):
        phi, gamma = _risk_step_maps(D, Bw, conops.period_steps)
        M = np.empty((conops.horizon + 1, 2, N_STATES))
        M[0] = XY
        for k in range(conops.horizon):
            M[k + 1] = M[k] @ phi
    return ReachOperators(phi=phi, gamma=gamma, M=M)


def reach_tangents(
    D: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    Bw: np.ndarray,
    ops: ReachOperators,
    period: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Forward-mode derivatives ``(dM, dGamma)`` along the ``p = m r`` directions
    ``dD_ab = outer(left[a], right[b])`` (``left`` ``(m, n)``, ``right`` ``(r, n)``; index
    ``a r + b``): ``dM`` ``(T + 1, p, 2, n)``, ``dGamma`` ``(p, n, q)``.

    In closed form from the powers ``P_i = D^i`` (``N`` = ``period``):
    ``dPhi = sum_{i<N} P_i dD P_{N-1-i}`` and, with ``C_j = sum_{i<j} P_i B_w``,
    ``dGamma = sum_{j<N-1} P_j dD C_{N-1-j}``; each term is an outer product, so both cost
    ``O(N m r n^2)``, and ``dM_{k+1} = dM_k Phi + M_k dPhi``.
    """
    n, m, r = D.shape[0], left.shape[0], right.shape[0]
    powers = np.empty((period, n, n))
    powers[0] = np.eye(n)
    for i in range(1, period):
        powers[i] = D @ powers[i - 1]
    P_left = powers @ left.T  # (N, n, m): P_i l_a
    right_P = right @ powers  # (N, r, n): r_b^T P_i
    d_phi = np.einsum("iza,ibj->abzj", P_left, right_P[::-1]).reshape(m * r, n, n)
    partial = np.cumsum(powers @ Bw, axis=0)  # C_{j+1}
    right_C = right @ partial[: period - 1][::-1]  # r_b^T C_{N-1-j} for j = 0..N-2
    d_gamma = np.einsum("jza,jbq->abzq", P_left[: period - 1], right_C)
    d_gamma = d_gamma.reshape(m * r, n, Bw.shape[1])
    T, p = ops.M.shape[0] - 1, m * r
    # M_k dPhi for every k and direction as one product: (2T, n) @ (n, p n).
    driven = ops.M[:T].reshape(2 * T, n) @ d_phi.transpose(1, 0, 2).reshape(n, p * n)
    driven = driven.reshape(T, 2, p, n).transpose(0, 2, 1, 3)
    dM = np.zeros((T + 1, p, 2, n))
    for k in range(T):
        dM[k + 1] = (dM[k].reshape(2 * p, n) @ ops.phi).reshape(p, 2, n) + driven[k]
    return dM, d_gamma


@dataclass
class Footprints:
    """World (x, y) footprints of the reach sets at risk steps ``k = 0..T``.

    ``generators[k]`` is ``(2, g0 + T gw)``: the first ``g0`` columns map ``X0``, then block
    ``l`` (``gw`` columns) maps the gust of risk step ``l``; blocks ``l >= k`` are zero padding.
    """

    centers: np.ndarray  # (T + 1, 2)
    generators: np.ndarray  # (T + 1, 2, g)
    n_initial: int
    n_disturbance: int


def footprint_centers(ops: ReachOperators, conops: Conops, references: np.ndarray) -> np.ndarray:
    """Footprint centres ``(W, T + 1, 2)`` of ``conops``'s reach sets along each of ``W``
    references ``(W, T + 1, 2)``: a mission's windows share everything else."""
    centers = ops.M @ conops.initial_set.center + references
    W = conops.disturbance
    if W is not None:
        gust_center = ops.M[: conops.horizon] @ ops.gamma @ W.center  # (T, 2)
        centers[:, 1:] += np.cumsum(gust_center, axis=0)
    return centers


def footprints(ops: ReachOperators, conops: Conops) -> Footprints:
    X0 = conops.initial_set
    T = conops.horizon
    centers = footprint_centers(ops, conops, conops.reference_xy[None])[0]
    g0 = X0.n_generators
    W = conops.disturbance
    gw = 0 if W is None else W.n_generators
    gens = np.zeros((T + 1, 2, g0 + T * gw))
    gens[:, :, :g0] = ops.M @ X0.generators
    if W is not None:
        H = ops.M[:T] @ ops.gamma  # (T, 2, q)
        blocks = H @ W.generators  # (T, 2, gw)
        for k in range(1, T + 1):
            gens[k, :, g0 : g0 + k * gw] = np.concatenate(list(blocks[:k]), axis=1)
    return Footprints(centers=centers, generators=gens, n_initial=g0, n_disturbance=gw)


def reach_sets(
    D: np.ndarray, Bw: np.ndarray, conops: Conops, max_order: float | None = None
) -> list[Zonotope]:
    """Full-state reach sets (error coordinates) at risk steps ``0..T``.

    With ``max_order`` each set is reduced by Girard's method after every step (a sound
    over-approximation); without it the sets are exact and grow by ``g_w`` generators a step.
    """
    phi, gamma = _risk_step_maps(
        check_matrix("D", D, (N_STATES, N_STATES)), Bw, conops.period_steps
    )
    gust = None if conops.disturbance is None else conops.disturbance.linear_map(gamma)
    sets = [conops.initial_set]
    for _ in range(conops.horizon):
        nxt = sets[-1].linear_map(phi)
        if gust is not None:
            nxt = nxt.minkowski_sum(gust)
        if max_order is not None:
            nxt = nxt.reduce_order(max_order)
        sets.append(nxt)
    return sets


def check_footprint_areas(areas: np.ndarray, generators: np.ndarray) -> None:
    """Risk divides by footprint area: a flat footprint has no defined risk.

    Flatness is judged relative to the footprint's own size (a converging flight shrinks its
    sets by orders of magnitude without making them flat).
    """
    size = np.abs(generators).sum(axis=(-2, -1))
    bad = np.flatnonzero(~(areas > 1e-12 * size**2) | ~(size > 0) | ~np.isfinite(size))
    if bad.size:
        raise GeometryError(
            f"reach-set footprint at risk step {int(bad[0]) + 1} has zero area: the initial set "
            "(or disturbance) must have extent in x and y, e.g. a position-uncertainty box"
        )

"""Linearised quadrotor dynamics at hover, per hazard cause, and the LQR baseline.

The model is the physically consistent hover linearisation recommended by the design brief
(the paper's matrices are typeset inconsistently; see ``docs/model.md``):

* state ``x = [x, y, z, phi, theta, psi, u, v, w, p, q, r]`` in a north-east-down frame
  (position, Euler angles, body velocities, body rates);
* input ``u = [df, tau_x, tau_y, tau_z]``: thrust deviation from hover ``m g`` (positive up)
  and body torques;
* disturbance ``w = [f_x, f_y, f_z, tau_x, tau_y, tau_z]``: wind forces and torques.

Continuous-time equations: position' = velocity, angles' = rates, ``u' = -g theta``,
``v' = g phi``, ``w' = -df / m`` (NED: thrust up is -z), rates' = torque / J, and the wind
adds ``f / m`` to the velocities and ``tau / J`` to the rates.

Hazard causes (paper, Section V-B): a deficient rotor scales ``B`` by 0.4; a position-sensor
error adds 0.6 on the x and y position diagonal of ``A``; wind adds ``B_w w`` with ``w`` in a
zonotope ``W``.  All models are discretised with a zero-order hold at ``dt = 0.01 s``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm, solve, solve_discrete_are

from prreach_gcs.domain import MODEL_DT_S, Cause
from prreach_gcs.engine.errors import ArgumentError, check_matrix
from prreach_gcs.engine.zonotope import Zonotope

__all__ = [
    "DEFAULT_DECAY_RATE_PER_S",
    "LQR_Q",
    "LQR_R",
    "N_DISTURBANCES",
    "N_INPUTS",
    "N_STATES",
    "PAPER_WIND",
    "STATE_NAMES",
    "Cause",
    "LinearModel",
    "VehicleParams",
    "WindModel",
    "continuous_model",
    "discrete_model",
    "discretize",
    "is_stable",
    "lqr_gain",
    "radius_bound",
    "spectral_radius",
]

N_STATES = 12
# Required closed-loop decay (1/s), see radius_bound: Schur stability with a margin, so a loop
# on the boundary is not "stable" by rounding.
DEFAULT_DECAY_RATE_PER_S = 0.1
N_INPUTS = 4
N_DISTURBANCES = 6
STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
# Index helpers, named after the state they address.
X, Y, Z, PHI, THETA, PSI, U, V, W, P, Q, R = range(N_STATES)

ROTOR_EFFECTIVENESS = 0.4  # paper: alpha_dr
SENSOR_DRIFT = 0.6  # paper: alpha_se^x = alpha_se^y


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters (paper, Section V-B)."""

    mass_kg: float = 1.5
    gravity_m_s2: float = 9.81
    jx_kg_m2: float = 0.02
    jy_kg_m2: float = 0.02
    jz_kg_m2: float = 0.04


@dataclass(frozen=True)
class LinearModel:
    """A linear model ``x' = A x + B u + B_w w`` (continuous) or ``x+ = ...`` (discrete)."""

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    cause: Cause
    dt: float | None = None  # None for continuous time
    params: VehicleParams = field(default_factory=VehicleParams)


def continuous_model(
    cause: Cause | str = Cause.NONE, params: VehicleParams | None = None
) -> LinearModel:
    """Continuous-time hover linearisation under ``cause``."""
    cause = Cause(cause)
    params = params or VehicleParams()
    g, m = params.gravity_m_s2, params.mass_kg
    inertia = np.array([params.jx_kg_m2, params.jy_kg_m2, params.jz_kg_m2])

    A = np.zeros((N_STATES, N_STATES))
    A[[X, Y, Z], [U, V, W]] = 1.0
    A[[PHI, THETA, PSI], [P, Q, R]] = 1.0
    A[U, THETA] = -g
    A[V, PHI] = g

    B = np.zeros((N_STATES, N_INPUTS))
    B[W, 0] = -1.0 / m
    B[[P, Q, R], [1, 2, 3]] = 1.0 / inertia

    Bw = np.zeros((N_STATES, N_DISTURBANCES))
    Bw[[U, V, W], [0, 1, 2]] = 1.0 / m
    Bw[[P, Q, R], [3, 4, 5]] = 1.0 / inertia

    if cause is Cause.ROTOR:
        B = ROTOR_EFFECTIVENESS * B
    elif cause is Cause.SENSOR:
        A[X, X] += SENSOR_DRIFT
        A[Y, Y] += SENSOR_DRIFT
    return LinearModel(A=A, B=B, Bw=Bw, cause=cause, params=params)


def discrete_model(
    cause: Cause | str = Cause.NONE,
    dt: float = MODEL_DT_S,
    params: VehicleParams | None = None,
) -> LinearModel:
    """Zero-order-hold discretisation of :func:`continuous_model` at ``dt`` seconds.

    Inputs and disturbances are held constant over each step, so one matrix exponential of the
    augmented system gives ``A_d``, ``B_d`` and ``B_w,d`` exactly.
    """
    return discretize(continuous_model(cause, params), dt)


def discretize(model: LinearModel, dt: float = MODEL_DT_S) -> LinearModel:
    """Zero-order hold of a continuous ``model`` at ``dt`` seconds (see :func:`discrete_model`)."""
    if not np.isfinite(dt) or dt <= 0:
        raise ArgumentError(f"dt must be a positive number of seconds, got {dt!r}")
    n, m, q = N_STATES, N_INPUTS, N_DISTURBANCES
    augmented = np.zeros((n + m + q, n + m + q))
    augmented[:n, :n] = model.A
    augmented[:n, n : n + m] = model.B
    augmented[:n, n + m :] = model.Bw
    phi = expm(augmented * dt)
    return LinearModel(
        A=phi[:n, :n],
        B=phi[:n, n : n + m],
        Bw=phi[:n, n + m :],
        cause=model.cause,
        dt=dt,
        params=model.params,
    )


# LQR weights by Bryson's rule: 1 / (acceptable excursion)^2 per state and input.
# Position 1 m (altitude 0.5 m), attitude 0.35 rad (~20 deg), yaw 0.5 rad, velocity 2 m/s,
# rates 2 rad/s; thrust deviation 5 N, roll/pitch torque 0.1 N m, yaw torque 0.05 N m.
LQR_Q = np.diag(1.0 / np.array([1.0, 1.0, 0.5, 0.35, 0.35, 0.5, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]) ** 2)
LQR_R = np.diag(1.0 / np.array([5.0, 0.1, 0.1, 0.05]) ** 2)


def lqr_gain(
    model: LinearModel, Q: np.ndarray | None = None, R: np.ndarray | None = None
) -> np.ndarray:
    """Discrete LQR gain ``K`` (4 x 12) for ``u = -K x`` on a discrete ``model``.

    ``K = (R + B' X B)^-1 B' X A`` with ``X`` the stabilising solution of the discrete Riccati
    equation: python-control's ``dlqr`` without slycot, the same scipy calls (a test checks the
    two agree), without importing python-control, whose import (matplotlib, scipy.signal)
    costs more than a whole assessment.
    """
    if model.dt is None:
        raise ArgumentError("lqr_gain needs a discrete model; call discrete_model() first")
    Q = check_matrix("Q", LQR_Q if Q is None else Q, (N_STATES, N_STATES))
    R = check_matrix("R", LQR_R if R is None else R, (N_INPUTS, N_INPUTS))
    cross = np.zeros((N_STATES, N_INPUTS))
    X = solve_discrete_are(model.A, model.B, Q, R, e=None, s=cross)
    return solve(model.B.T @ X @ model.B + R, model.B.T @ X @ model.A + cross.T)


def spectral_radius(matrix: np.ndarray) -> float:
    """Largest eigenvalue modulus; a discrete closed loop is Schur-stable iff this is < 1."""
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def radius_bound(model: LinearModel, decay_rate_per_s: float) -> float:
    """The largest spectral radius a closed loop of ``model`` may have to count as stable:
    ``exp(-rate * dt)``, every mode shrinking at least ``decay_rate_per_s`` (1/s).

    The one definition of "stable": what the optimiser enforces and what every result states.
    """
    if model.dt is None:
        raise ArgumentError("a stability bound needs a discrete model; call discrete_model()")
    return float(np.exp(-decay_rate_per_s * model.dt))


def is_stable(radius: float, bound: float) -> bool:
    """Whether a closed loop of spectral ``radius`` is stable under :func:`radius_bound`'s
    ``bound`` (at most it: the optimiser's constraint, met with equality at its boundary)."""
    return bool(radius <= bound)


@dataclass(frozen=True)
class WindModel:
    """Wind disturbance set ``W`` for a mean wind velocity.

    The paper gives ``W`` as the box covering N(mean, 0.03) with mean
    ``[0.05, 0.31, 0, -0.005, -0.03, 0]`` (forces in N, torques in N m).  We read that mean
    as linear drag of a steady wind, ``f = drag * v_wind`` with the torques a fixed fraction
    of the forces, calibrated so the paper's mean is a 0.5 m/s northerly plus 3.1 m/s easterly
    component.  The box spans ``n_sigma`` standard deviations per component (3 sigma covers
    99.7 % of each marginal).  Gusts are held for one risk period (see ``engine.reach``).
    """

    drag_n_per_m_s: float = 0.1
    torque_per_force_m: float = -0.1
    sigma: float = 0.03
    n_sigma: float = 3.0

    def mean(self, wind_n_m_s: float, wind_e_m_s: float) -> np.ndarray:
        """Mean disturbance ``[f_x, f_y, f_z, tau_x, tau_y, tau_z]`` for a steady wind."""
        force = self.drag_n_per_m_s * np.array([wind_n_m_s, wind_e_m_s])
        torque = self.torque_per_force_m * force
        return np.array([force[0], force[1], 0.0, torque[0], torque[1], 0.0])

    def disturbance_set(self, wind_n_m_s: float, wind_e_m_s: float) -> Zonotope:
        """The zonotope ``W``: a box of half-width ``n_sigma * sigma`` around the mean."""
        half_width = np.full(N_DISTURBANCES, self.n_sigma * self.sigma)
        return Zonotope.from_box(self.mean(wind_n_m_s, wind_e_m_s), half_width)

    def speed_for_mean(self, mean: np.ndarray) -> tuple[float, float]:
        """Inverse of :meth:`mean` on the force part: the wind (north, east) in m/s."""
        return float(mean[0] / self.drag_n_per_m_s), float(mean[1] / self.drag_n_per_m_s)


PAPER_WIND = (0.5, 3.1)  # m/s north, east: gives the paper's mean disturbance under WindModel()

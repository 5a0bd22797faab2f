"""What each hazard cause does to the vehicle, per hazard model: ``uniform`` or ``city``.

``uniform`` is the paper's (Section V-B, :mod:`prreach_gcs.engine.dynamics`): ``B`` scaled by
0.4, a 0.6 drift on the position diagonal, a 3-sigma box of 0.03 N about the wind's mean, and
every cause starting from the assessment's position box.  The reproduction keeps it.

``city`` derives each cause from published numbers (``docs/engine.md``, "Hazard models per
cause", gives every number and its source):

* **GPS glitch**: PX4's EKF2 fuses a GNSS position whose innovation is within
  ``EKF2_GPS_P_GATE`` (5 SD) of a receiver that meets ``EKF2_REQ_EPH`` (3 m), so an error of up
  to 15 m enters the estimate before it is rejected: the onset set is a +-15 m box.  The
  dynamics stay nominal; the horizon is the time the nominal loop takes to bring the
  footprint back inside the assessment's position box, capped by EKF2's 7 s reset timeout.
* **Deficient rotor**: an X quad with PX4 SIH's geometry, thrust-to-weight 2, one rotor giving
  60 % of its command: ``B`` becomes ``B G E G^-1`` and the hover wrench it no longer gives is
  a constant disturbance.  The linear reach set is only that of the flight while no rotor
  saturates (commands in ``[0, T_max]``), so :func:`rotor_headroom_n` says by how much a gain
  set stays inside over a window, exactly, and :func:`reference_gain` (the PRR solves'
  reference) is the LQR with its input weight raised, by bisection, until it stays inside.
* **Wind**: MIL-F-8785C's low-altitude Dryden intensities at the mission's altitude, with the
  mean wind of its logarithmic profile; a gust is held for one risk period (as in
  :mod:`prreach_gcs.engine.reach`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from prreach_gcs.domain import HAZARD_MODELS, MODEL_DT_S, Cause, HazardModelName
from prreach_gcs.engine.dynamics import (
    LQR_R,
    N_DISTURBANCES,
    LinearModel,
    VehicleParams,
    WindModel,
    continuous_model,
    discrete_model,
    discretize,
    lqr_gain,
)
from prreach_gcs.engine.errors import ArgumentError
from prreach_gcs.engine.problem import position_box
from prreach_gcs.engine.zonotope import Zonotope

__all__ = [
    "DEFICIENT_ROTOR_EFFECTIVENESS",
    "EKF2_GPS_P_GATE_SD",
    "EKF2_REQ_EPH_M",
    "EKF2_RESET_TIMEOUT_S",
    "HAZARD_MODELS",
    "CauseModel",
    "HazardModelName",
    "RotorLimits",
    "cause_model",
    "dryden_sigmas_m_s",
    "gps_glitch_m",
    "mean_wind_at_m_s",
    "recovery_horizon_s",
    "reference_gain",
    "rotor_headroom_n",
    "rotor_mixer",
]

# PX4 EKF2 defaults (src/modules/ekf2/params_gnss.yaml, the parameter reference, EKF/common.h).
EKF2_GPS_P_GATE_SD = 5.0  # innovation gate of GNSS position fusion, standard deviations
EKF2_REQ_EPH_M = 3.0  # largest horizontal accuracy (eph) a receiver may report to be used
EKF2_RESET_TIMEOUT_S = 7.0  # reset_timeout_max: dead reckoning before a reset to GNSS
# PX4 SIH defaults (src/modules/simulation/simulator_sih/sih_params.yaml).
SIH_ARM_M = 0.2  # SIH_L_ROLL = SIH_L_PITCH: half the distance between opposite motors
SIH_T_MAX_N = 5.0  # SIH_T_MAX, with SIH_MASS 1 kg: thrust-to-weight 4 x 5 / 9.81 = 2.04
SIH_Q_MAX_NM = 0.1  # SIH_Q_MAX: a propeller's reaction torque at full thrust
THRUST_TO_WEIGHT = 2.0  # SIH's 2.04, rounded down
DEFICIENT_ROTOR_EFFECTIVENESS = 0.6  # the deficient rotor gives 60 % of its command
DEFICIENT_ROTOR = 0  # PX4's motor 1, front right
# MIL-F-8785C section 3.7 (MIL-HDBK-1797 appendix A): low altitude, below 1000 ft.
FT_M = 0.3048
DRYDEN_REFERENCE_FT = 20.0  # W20: the wind speed 20 ft above ground
DRYDEN_ROUGHNESS_FT = 2.0  # z0 of the mean-wind profile, flight phases other than C
DRYDEN_MIN_FT, DRYDEN_MAX_FT = 10.0, 1000.0  # where the low-altitude model holds
N_SIGMA = 3.0  # a box of 3 sigma per component, as the paper's W
# reference_gain's search for the input weight: R x 2^k up to R x 2^MAX_DOUBLINGS, then a
# bisection of the factor to within WEIGHT_TOLERANCE (relative).
MAX_DOUBLINGS = 16
WEIGHT_TOLERANCE = 0.01


def gps_glitch_m() -> float:
    """Largest GNSS position error EKF2 fuses before rejecting it: gate x required accuracy."""
    return EKF2_GPS_P_GATE_SD * EKF2_REQ_EPH_M


def rotor_mixer(params: VehicleParams | None = None) -> np.ndarray:
    """``G`` (4 x 4): rotor thrusts (up, N) to ``[thrust up, tau_x, tau_y, tau_z]``, X quad.

    PX4's quad X order: 1 front right (CCW), 2 rear left (CCW), 3 front left (CW), 4 rear
    right (CW); body x forward, y right, z down, so a thrust ``t`` at ``(x, y)`` gives
    ``tau_x = -y t``, ``tau_y = x t`` and a CCW propeller's reaction ``tau_z = -(Q/T) t``.
    """
    del params  # the geometry is SIH's whatever the mass
    arm, yaw = SIH_ARM_M, SIH_Q_MAX_NM / SIH_T_MAX_N
    x = np.array([arm, -arm, arm, -arm])
    y = np.array([arm, -arm, -arm, arm])
    spin = np.array([-1.0, -1.0, 1.0, 1.0])  # CCW rotors' reaction is negative about z (down)
    return np.vstack([np.ones(4), -y, x, yaw * spin])


@dataclass(frozen=True)
class RotorLimits:
    """What the rotors can give: each command clips at ``[0, max_thrust_n]``."""

    mixer: np.ndarray
    hover_thrust_n: float  # each rotor's command at hover
    max_thrust_n: float

    @classmethod
    def of(cls, params: VehicleParams) -> RotorLimits:
        weight = params.mass_kg * params.gravity_m_s2
        return cls(rotor_mixer(params), weight / 4, THRUST_TO_WEIGHT * weight / 4)

    def commands(self, u: np.ndarray) -> np.ndarray:
        """Rotor commands for inputs ``u`` (``[..., 4]``: thrust deviation, torques)."""
        return self.hover_thrust_n + np.asarray(u) @ np.linalg.inv(self.mixer).T

    def saturate(self, u: np.ndarray, effectiveness: np.ndarray) -> np.ndarray:
        """The input the airframe gets: commands clipped, each rotor at its effectiveness,
        mixed back (relative to hover)."""
        given = np.clip(self.commands(u), 0.0, self.max_thrust_n) * effectiveness
        return (given - self.hover_thrust_n) @ self.mixer.T


@dataclass(frozen=True)
class CauseModel:
    """One cause under one hazard model: dynamics, disturbance, onset set and horizon."""

    cause: Cause
    hazard_model: HazardModelName
    model: LinearModel  # discrete, at the model rate
    disturbance: Zonotope | None  # W, in the disturbance coordinates of ``model.Bw``
    onset_half_width_m: float  # the (x, y) box each window of the cause starts from
    horizon_s: float | None  # how long the cause lasts from onset (None: the rest of the flight)
    rotor_effectiveness: np.ndarray = field(default_factory=lambda: np.ones(4))
    rotor_limits: RotorLimits | None = None  # when set, gains must keep rotor headroom

    def describe(self) -> dict[str, object]:
        """The figures an assessment reports with its results."""
        return {
            "onset_half_width_m": self.onset_half_width_m,
            "horizon_s": self.horizon_s,
            "disturbance_center": None
            if self.disturbance is None
            else self.disturbance.center.tolist(),
            "rotor_effectiveness": self.rotor_effectiveness.tolist(),
        }


def cause_model(
    cause: Cause,
    hazard_model: HazardModelName = "uniform",
    *,
    wind_m_s: tuple[float, float] = (0.0, 0.0),
    altitude_m: float = 60.0,
    position_uncertainty_m: float = 5.0,
    K_nominal: np.ndarray | None = None,
) -> CauseModel:
    """``cause`` under ``hazard_model``; ``wind_m_s`` is the mean wind (``uniform``) or W20,
    the wind 20 ft above ground (``city``); ``K_nominal`` (the nominal LQR by default) gives
    the GPS glitch's recovery horizon."""
    if hazard_model == "uniform":
        disturbance = WindModel().disturbance_set(*wind_m_s) if cause is Cause.WIND else None
        return CauseModel(cause, "uniform", discrete_model(cause), disturbance,
                          position_uncertainty_m, None)  # fmt: skip
    if hazard_model != "city":
        raise ArgumentError(f"unknown hazard model {hazard_model!r}; known: {HAZARD_MODELS}")
    nominal = discrete_model(Cause.NONE)
    # Rotors saturate whatever the cause: every city cause's gains must keep headroom.
    base = CauseModel(cause, "city", nominal, None, position_uncertainty_m, None,
                      rotor_limits=RotorLimits.of(nominal.params))  # fmt: skip
    if cause is Cause.SENSOR:
        onset = gps_glitch_m()
        horizon = recovery_horizon_s(nominal, onset, position_uncertainty_m, K_nominal)
        return replace(base, onset_half_width_m=onset, horizon_s=horizon)
    if cause is Cause.ROTOR:
        return _deficient_rotor(base)
    if cause is Cause.WIND:
        return replace(base, disturbance=dryden_disturbance(wind_m_s, altitude_m))
    return base


def recovery_horizon_s(
    model: LinearModel,
    onset_m: float,
    inside_m: float,
    K: np.ndarray | None = None,
    cap_s: float = EKF2_RESET_TIMEOUT_S,
) -> float:
    """Time for the closed loop's footprint from a +-``onset_m`` box to be back inside
    +-``inside_m`` in both x and y (exact: a box's extent is the sum of its generators'
    magnitudes), at most ``cap_s``."""
    K = lqr_gain(model) if K is None else K
    D = model.A - model.B @ K
    generators = np.zeros((D.shape[0], 2))
    generators[0, 0] = generators[1, 1] = onset_m
    dt = model.dt or MODEL_DT_S
    for step in range(round(cap_s / dt)):
        if np.abs(generators[:2]).sum(axis=1).max() <= inside_m:
            return step * dt
        generators = D @ generators
    return cap_s


def _deficient_rotor(base: CauseModel) -> CauseModel:
    """One rotor at 60 %: ``B G E G^-1``, and the hover wrench it no longer gives as ``W``."""
    params = base.model.params
    limits = RotorLimits.of(params)
    effectiveness = np.ones(4)
    effectiveness[DEFICIENT_ROTOR] = DEFICIENT_ROTOR_EFFECTIVENESS
    G = limits.mixer
    continuous = continuous_model(Cause.NONE, params)
    B = continuous.B @ G @ np.diag(effectiveness) @ np.linalg.inv(G)
    lost = -(1.0 - effectiveness[DEFICIENT_ROTOR]) * limits.hover_thrust_n * G[:, DEFICIENT_ROTOR]
    wrench = np.zeros(N_DISTURBANCES)
    wrench[2] = -lost[0]  # f_z is down (NED), the lost thrust was up
    wrench[3:] = lost[1:]
    model = replace(discretize(replace(continuous, B=B)), cause=Cause.ROTOR)
    return replace(base, model=model, disturbance=Zonotope.point(wrench),
                   rotor_effectiveness=effectiveness, rotor_limits=limits)  # fmt: skip


def mean_wind_at_m_s(w20_m_s: float, altitude_m: float) -> float:
    """MIL-F-8785C's mean-wind profile: ``W20 ln(h / z0) / ln(20 ft / z0)``."""
    h = _dryden_altitude_ft(altitude_m)
    return (
        w20_m_s
        * math.log(h / DRYDEN_ROUGHNESS_FT)
        / math.log(DRYDEN_REFERENCE_FT / DRYDEN_ROUGHNESS_FT)
    )


def dryden_sigmas_m_s(w20_m_s: float, altitude_m: float) -> tuple[float, float, float]:
    """Low-altitude turbulence intensities ``(sigma_u, sigma_v, sigma_w)``:
    ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` (h ft)."""
    h = _dryden_altitude_ft(altitude_m)
    sigma_w = 0.1 * w20_m_s
    sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    return sigma_u, sigma_u, sigma_w


def dryden_disturbance(wind_m_s: tuple[float, float], altitude_m: float) -> Zonotope:
    """``W``: the mean wind at ``altitude_m`` (``wind_m_s`` is W20, its direction kept) and
    a 3-sigma box of Dryden gusts, as forces by :class:`WindModel`'s drag and torque arm."""
    w20 = math.hypot(*wind_m_s)
    wind = WindModel()
    scale = mean_wind_at_m_s(w20, altitude_m) / w20 if w20 > 0 else 0.0
    mean = wind.mean(wind_m_s[0] * scale, wind_m_s[1] * scale)
    sigma_u, sigma_v, sigma_w = dryden_sigmas_m_s(w20, altitude_m)
    force = N_SIGMA * wind.drag_n_per_m_s * np.array([sigma_u, sigma_v, sigma_w])
    torque = abs(wind.torque_per_force_m) * force[:2]
    return Zonotope.from_box(mean, np.concatenate([force, torque, [0.0]]))


def _dryden_altitude_ft(altitude_m: float) -> float:
    """The altitude in feet, within where the low-altitude model holds (10 to 1000 ft)."""
    return min(max(altitude_m / FT_M, DRYDEN_MIN_FT), DRYDEN_MAX_FT)


def rotor_headroom_n(
    model: LinearModel,
    K: np.ndarray,
    limits: RotorLimits,
    initial_set: Zonotope,
    disturbance: Zonotope | None,
    horizon: int,
    period_steps: int,
) -> float:
    """Least margin (N) of any rotor command to ``[0, T_max]`` over a window, exactly.

    The reach set is propagated model step by model step (a gust held for a risk period, as
    in :mod:`prreach_gcs.engine.reach`); each rotor's command ``T_h + a x`` (``a`` the row of
    ``-G^-1 K``) ranges over ``a c +- |a G_x|_1`` on a zonotope.  Negative: some command
    saturates, and the linear reach set is not the flight's.
    """
    rows = -np.linalg.inv(limits.mixer) @ K
    D = model.A - model.B @ K
    n_w = 0 if disturbance is None else disturbance.generators.shape[1]
    center = initial_set.center.copy()
    generators = np.zeros((D.shape[0], initial_set.generators.shape[1] + horizon * n_w))
    generators[:, : initial_set.generators.shape[1]] = initial_set.generators
    w_center = np.zeros(model.Bw.shape[1]) if disturbance is None else disturbance.center
    w_push = model.Bw @ (np.zeros((model.Bw.shape[1], 0)) if disturbance is None
                         else disturbance.generators)  # fmt: skip
    least = math.inf
    for k in range(horizon):
        block = slice(initial_set.generators.shape[1] + k * n_w,
                      initial_set.generators.shape[1] + (k + 1) * n_w)  # fmt: skip
        for _ in range(period_steps):
            mid = limits.hover_thrust_n + rows @ center
            spread = np.abs(rows @ generators).sum(axis=1)
            least = min(least, float(np.min(mid - spread)),
                        float(np.min(limits.max_thrust_n - mid - spread)))  # fmt: skip
            center = D @ center + model.Bw @ w_center
            generators = D @ generators
            generators[:, block] += w_push
    return least


def reference_gain(cause_model: CauseModel, horizon: int, period_steps: int) -> np.ndarray:
    """The cause's reference gains: its LQR, with the input weight ``R`` scaled by the least
    factor ``rho >= 1`` that keeps every rotor command inside ``[0, T_max]`` over a window
    of ``horizon`` risk steps from the cause's onset set (:func:`rotor_headroom_n` >= 0).

    A shorter window is a prefix of this one, so the headroom holds on every window.  ``rho``
    is doubled until the headroom is non-negative, then bisected (geometrically) to within
    :data:`WEIGHT_TOLERANCE`; the gains returned are always the bracket's feasible end, so
    their headroom is checked, not assumed.  A larger ``R`` asks less of the rotors (the
    headroom grows with it until the slower loop's larger error eats the margin).  No rotor
    limits (``uniform``), an LQR that keeps headroom already, or no factor up to
    ``2^MAX_DOUBLINGS`` that does (the PRR-offline sets are then reported as saturating, not
    verified): the LQR itself.
    """
    model, limits = cause_model.model, cause_model.rotor_limits
    K = lqr_gain(model)
    if limits is None:
        return K
    initial = position_box(np.zeros(2), cause_model.onset_half_width_m)

    def headroom(rho: float) -> tuple[float, np.ndarray]:
        gains = K if rho == 1.0 else lqr_gain(model, R=rho * LQR_R)
        return rotor_headroom_n(model, gains, limits, initial, cause_model.disturbance,
                                horizon, period_steps), gains  # fmt: skip

    low, high = 1.0, 1.0
    margin, K_high = headroom(high)
    while margin < 0:
        if high >= 2.0**MAX_DOUBLINGS:  # e.g. a position box of tens of metres
            return K  # no weight keeps the rotors inside: its sets are reported saturating
        low, high = high, 2.0 * high
        margin, K_high = headroom(high)
    while high / low > 1.0 + WEIGHT_TOLERANCE:
        middle = math.sqrt(low * high)
        margin, gains = headroom(middle)
        if margin >= 0:
            high, K_high = middle, gains
        else:
            low = middle
    return K_high

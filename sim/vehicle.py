"""The simulated airframe: the engine's 12-state hover model under a gain set, at 100 Hz.

The simulator and the risk engine share one model: matrices come from
:func:`prreach_gcs.engine.dynamics.discrete_model` per hazard cause and the default gain is
:func:`~prreach_gcs.engine.dynamics.lqr_gain` of the nominal model.  Each step applies
``u = -K (x - x_ref)`` and a wind disturbance drawn uniformly in
``WindModel().disturbance_set(wind_n, wind_e)`` and held for ``gust_steps`` steps.

The sensor-error cause adds ``0.6`` on the x/y position diagonal.  The engine's states are
tracking errors ``x - x_ref`` (the paper regulates to its target at the origin), so that drift
is proportional to the horizontal tracking error; the simulator applies it the same way, which
makes the engine's reach sets those of the flight the simulator flies.

With the ``city`` hazard model (:mod:`prreach_gcs.engine.cause_models`) the rotors saturate:
each step's input goes through the rotor commands, clipped to ``[0, T_max]``, each rotor at its
effectiveness (the deficient rotor at 60 %) and mixed back; unclipped, that is exactly the
engine's ``B G E G^-1 u`` plus the lost hover wrench.  Gusts are Dryden's at the vehicle's
height (the set wind is W20).  A GPS glitch moves the estimate, which the simulator does not
model: its sensor fault flies the nominal dynamics under ``city``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prreach_gcs.domain import DEFAULT_HAZARD_MODEL
from prreach_gcs.domain import MODEL_DT_S as DT_S  # the simulator steps at the model's rate
from prreach_gcs.engine.cause_models import (
    CauseModel,
    HazardModelName,
    cause_model,
    dryden_disturbance,
)
from prreach_gcs.engine.dynamics import (
    N_STATES,
    Cause,
    LinearModel,
    WindModel,
    lqr_gain,
    spectral_radius,
)
from prreach_gcs.engine.zonotope import Zonotope

__all__ = ["DT_S", "GainCheck", "Vehicle"]

_FAULT_CAUSES = (Cause.ROTOR, Cause.SENSOR)


@dataclass(frozen=True)
class GainCheck:
    """Why a candidate gain set is (not) acceptable."""

    ok: bool
    reason: str
    spectral_radius: float


class Vehicle:
    """State, active gain set, hazard causes and wind of one simulated quadrotor.

    Parameters
    ----------
    rng
        Random generator for gusts (seeded by the caller for reproducible runs).
    gust_steps
        Model steps each drawn gust is held for.
    hazard_model
        What each cause does (``uniform``: the paper's; ``city``: with saturation).
    """

    def __init__(
        self,
        rng: np.random.Generator,
        gust_steps: int = 10,
        hazard_model: HazardModelName = DEFAULT_HAZARD_MODEL,
    ) -> None:
        self.hazard_model = hazard_model
        self.cause_models: dict[Cause, CauseModel] = {
            c: cause_model(c, hazard_model) for c in Cause
        }
        self.models: dict[Cause, LinearModel] = {c: m.model for c, m in self.cause_models.items()}
        self.K = lqr_gain(self.models[Cause.NONE])
        self.x = np.zeros(N_STATES)
        self.rng = rng
        self.gust_steps = gust_steps
        self.wind_model = WindModel()
        self.wind_n_e = (0.0, 0.0)
        self.faults: list[Cause] = []  # active failure causes, most recent last
        self.gust = np.zeros(self.models[Cause.NONE].Bw.shape[1])
        self._gust_left = 0
        self.u = np.zeros(self.K.shape[0])  # the last control input

    @property
    def thrust_ratio(self) -> float:
        """Thrust over hover thrust (the input's first entry is the deviation from m g)."""
        params = self.models[Cause.NONE].params
        return 1.0 + float(self.u[0]) / (params.mass_kg * params.gravity_m_s2)

    @property
    def cause(self) -> Cause:
        """The hazard cause whose dynamics are active (the most recent fault wins)."""
        if self.faults:
            return self.faults[-1]
        return Cause.WIND if any(self.wind_n_e) else Cause.NONE

    @property
    def model(self) -> LinearModel:
        return self.models[self.cause]

    def set_fault(self, cause: Cause, active: bool) -> None:
        """Switch a fault cause on or off (idempotent)."""
        if cause not in _FAULT_CAUSES:
            raise ValueError(f"not a fault cause: {cause}")
        if cause in self.faults:
            self.faults.remove(cause)
        if active:
            self.faults.append(cause)

    def set_wind(self, north_m_s: float, east_m_s: float) -> None:
        self.wind_n_e = (float(north_m_s), float(east_m_s))
        self._gust_left = 0  # draw from the new set on the next step

    def check_gains(self, K: np.ndarray) -> GainCheck:
        """Accept ``K`` only if finite, 4 x 12 and Schur-stable with the current dynamics."""
        if K.shape != self.K.shape:
            return GainCheck(False, f"shape {K.shape}, expected {self.K.shape}", float("nan"))
        if not np.all(np.isfinite(K)):
            return GainCheck(False, "non-finite gain", float("nan"))
        model = self.model
        radius = spectral_radius(model.A - model.B @ K)
        if not radius < 1.0:
            return GainCheck(False, f"unstable closed loop (rho={radius:.4f})", radius)
        return GainCheck(True, f"stable (rho={radius:.4f})", radius)

    def tick_wind(self) -> None:
        """Advance the gust process one step (the wind blows on the ground too)."""
        if self._gust_left <= 0:
            wind_set = self._wind_set()
            self.gust = wind_set.sample(1, self.rng)[0]
            self._gust_left = self.gust_steps
        self._gust_left -= 1

    def _wind_set(self) -> Zonotope:
        if self.hazard_model == "city":
            return dryden_disturbance(self.wind_n_e, max(0.0, -float(self.x[2])))
        return self.wind_model.disturbance_set(*self.wind_n_e)

    def step(self, x_ref: np.ndarray) -> None:
        """Advance one model step of ``DT_S`` seconds tracking ``x_ref`` under the current gust."""
        model = self.model
        u = self.u = -self.K @ (self.x - x_ref)
        limits = self.cause_models[self.cause].rotor_limits
        if limits is not None:  # city: what the rotors give, on the airframe's own B
            u = limits.saturate(u, self.cause_models[self.cause].rotor_effectiveness)
            model = self.models[Cause.NONE]
        # Only the sensor cause's A has position columns beyond the identity (its drift), and
        # the drift acts on the tracking error: apply A about the reference's (x, y).
        about = np.zeros(N_STATES)
        if self.cause is Cause.SENSOR:
            about[:2] = x_ref[:2]
        self.x = about + model.A @ (self.x - about) + model.B @ u + model.Bw @ self.gust

    def rest_on_ground(self) -> None:
        """Landed: keep the horizontal position, zero everything else (no dynamics on ground)."""
        rest = np.zeros(N_STATES)
        rest[:2] = self.x[:2]
        rest[5] = self.x[5]
        self.x = rest
        self.u = np.zeros_like(self.u)

    def wind_estimate_m_s(self) -> tuple[float, float]:
        """The wind a PX4 estimator would report: the current gust's force read back as speed."""
        return self.wind_model.speed_for_mean(self.gust)

"""A PRReach case: one hazard cause on one CONOPS, with its baseline gains and thresholds.

This is the composition every caller needs (the ``solve`` and ``reproduce`` commands, the
service's assessment and online response): dynamics of the cause, LQR baselines, the paper's
thresholds from the nominal LQR, offline and online solves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prreach_gcs.engine.dynamics import (
    N_STATES,
    PAPER_WIND,
    Cause,
    LinearModel,
    WindModel,
    discrete_model,
    lqr_gain,
)
from prreach_gcs.engine.errors import ArgumentError
from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.engine.optimize import (
    DEFAULT_DECAY_RATE_PER_S,
    Form,
    GainSolution,
    nominal_thresholds,
    solve_prr,
)
from prreach_gcs.engine.polygon import DifferentiableIntegrand
from prreach_gcs.engine.reach import Conops, footprints, reach_operators, reach_sets
from prreach_gcs.engine.risk import polygon_batch
from prreach_gcs.engine.zonotope import Zonotope

__all__ = [
    "PAPER_HORIZON",
    "PAPER_PERIOD_STEPS",
    "PrrCase",
    "build_case",
    "footprint_bounds",
    "position_box",
    "state_set",
]

PAPER_HORIZON = 25  # risk steps (paper, Section V-B)
# Model steps per risk step: 8 x 10 ms = 80 ms, so the paper's 25 risk steps span 2 s, in which
# the nominal LQR crosses the 4 x 5 map from (5.5, 6) to within ~1 unit of the origin.
PAPER_PERIOD_STEPS = 8


def position_box(center_xy: np.ndarray, half_width: float) -> Zonotope:
    """A 12-D initial set: a square of ``half_width`` in (x, y), every other state exact."""
    center = np.zeros(N_STATES)
    center[:2] = center_xy
    return state_set(center, half_width)


def state_set(state: np.ndarray, position_half_width: float) -> Zonotope:
    """A state estimate as a set: ``state`` with a square position uncertainty.

    Risk divides by footprint area, so an online solve needs a set, not a point: the position
    uncertainty (e.g. from the estimator's horizontal accuracy) gives it.
    """
    half_widths = np.zeros(N_STATES)
    half_widths[:2] = position_half_width
    return Zonotope.from_box(np.asarray(state, dtype=float), half_widths)


@dataclass(frozen=True)
class PrrCase:
    """Everything needed to assess and solve one cause on one CONOPS."""

    cause: Cause
    model: LinearModel
    nominal_model: LinearModel
    conops: Conops
    K_lqr: np.ndarray  # the cause's LQR (what PRR stays close to)
    K_nominal: np.ndarray  # the nominal LQR (what defines the thresholds)
    decay_rate_per_s: float = DEFAULT_DECAY_RATE_PER_S  # required closed-loop decay (1/s)

    def thresholds(self, integrand: DifferentiableIntegrand) -> np.ndarray:
        return nominal_thresholds(self.nominal_model, self.conops, self.K_nominal, integrand)

    def solve_offline(
        self,
        integrand: DifferentiableIntegrand,
        hazard_map: HazardMap | None = None,
        form: Form = "k",
    ) -> GainSolution:
        """PRR-offline: the cause is present from the first risk step."""
        return solve_prr(
            self.model,
            self.conops,
            integrand,
            self.thresholds(integrand),
            self.K_lqr,
            form=form,
            hazard_map=hazard_map,
            decay_rate_per_s=self.decay_rate_per_s,
        )

    def nominal_set_at(self, step: int) -> Zonotope:
        """Reach set (error coordinates) at risk ``step`` of a nominal flight with the LQR."""
        if not 0 <= step < self.conops.horizon:
            raise ArgumentError(
                f"online start step must be in [0, {self.conops.horizon - 1}], got {step}"
            )
        D = self.nominal_model.A - self.nominal_model.B @ self.K_nominal
        calm = Conops(
            self.conops.initial_set,
            step,
            self.conops.period_steps,
            self.conops.reference_xy[: step + 1],
            self.conops.target_xy,
        )
        return reach_sets(D, self.nominal_model.Bw, calm)[-1] if step else self.conops.initial_set

    def nominal_state_at(self, initial_state: np.ndarray, step: int) -> np.ndarray:
        """Error state after ``step`` risk steps of a calm nominal flight from ``initial_state``."""
        D = self.nominal_model.A - self.nominal_model.B @ self.K_nominal
        phi = np.linalg.matrix_power(D, self.conops.period_steps)
        return np.linalg.matrix_power(phi, step) @ np.asarray(initial_state, dtype=float)

    def solve_online(
        self,
        integrand: DifferentiableIntegrand,
        start_step: int,
        current_set: Zonotope,
        hazard_map: HazardMap | None = None,
        form: Form = "k",
        K_start: np.ndarray | None = None,
        reaction_steps: int = 0,
        time_budget_s: float | None = None,
    ) -> GainSolution:
        """PRR-online: the cause appears at risk step ``start_step`` with the vehicle in
        ``current_set`` (error coordinates); solve for the remaining steps.

        Thresholds are the nominal LQR's step risks from the same set, i.e. "no riskier from
        here on than a normal flight would be".  ``reaction_steps`` and ``time_budget_s`` are
        passed to :func:`solve_prr` (in flight: the upload latency, and the solve deadline).
        """
        rest = self.conops.remaining(start_step, current_set)
        thresholds = nominal_thresholds(self.nominal_model, rest, self.K_nominal, integrand)
        return solve_prr(
            self.model,
            rest,
            integrand,
            thresholds,
            self.K_lqr,
            form=form,
            hazard_map=hazard_map,
            K_start=K_start,
            reaction_steps=reaction_steps,
            time_budget_s=time_budget_s,
            decay_rate_per_s=self.decay_rate_per_s,
        )


def build_case(
    cause: Cause | str,
    initial_set_world: Zonotope,
    target_xy: np.ndarray,
    *,
    horizon: int = PAPER_HORIZON,
    period_steps: int = PAPER_PERIOD_STEPS,
    wind_m_s: tuple[float, float] = PAPER_WIND,
    wind_model: WindModel | None = None,
) -> PrrCase:
    """The paper's regulation CONOPS for ``cause``: from ``initial_set_world`` to ``target_xy``.

    The wind cause uses the disturbance set of a steady ``wind_m_s`` (north, east); the paper's
    ``W`` by default.  The other causes have no disturbance.
    """
    cause = Cause(cause)
    disturbance = None
    if cause is Cause.WIND:
        disturbance = (wind_model or WindModel()).disturbance_set(*wind_m_s)
    conops = Conops.regulation(initial_set_world, target_xy, horizon, period_steps, disturbance)
    model = discrete_model(cause)
    nominal = discrete_model(Cause.NONE)
    return PrrCase(
        cause=cause,
        model=model,
        nominal_model=nominal,
        conops=conops,
        K_lqr=lqr_gain(model),
        K_nominal=lqr_gain(nominal),
    )


def footprint_bounds(cases: list[PrrCase], margin: float = 0.25) -> Bounds:
    """Bounding box of every LQR footprint of ``cases``, grown by ``margin`` of its size.

    A surrogate must be fitted over a domain that covers the footprints it will integrate; the
    margin leaves room for the optimiser to move them.
    """
    corners = []
    for case in cases:
        for model, K in ((case.model, case.K_lqr), (case.nominal_model, case.K_nominal)):
            fp = footprints(
                reach_operators(model.A - model.B @ K, model.Bw, case.conops), case.conops
            )
            corners.append(polygon_batch(fp.centers, fp.generators).vertices.reshape(-1, 2))
    points = np.vstack(corners)
    low, high = points.min(axis=0), points.max(axis=0)
    pad = margin * (high - low).max()
    return (
        float(low[0] - pad),
        float(high[0] + pad),
        float(low[1] - pad),
        float(high[1] + pad),
    )

"""What an assessment assumes (:class:`AssessmentConfig`), within stated physical limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

from prreach_gcs.domain import (
    HAZARD_CAUSES,
    HAZARD_MODELS,
    LOSS_OF_CONTROL_PER_H,
    MODEL_DT_S,
    HazardModelName,
    Outcome,
    loss_of_control_per_step,
)
from prreach_gcs.engine.dynamics import PAPER_WIND, Cause
from prreach_gcs.engine.reach import MAX_HORIZON
from prreach_gcs.service.errors import BadInputError

__all__ = [
    "MAX_LOSS_PER_H",
    "MAX_PERIOD_STEPS",
    "MAX_UNCERTAINTY_M",
    "MAX_WIND_M_S",
    "OFF_MAP_REASON",
    "AssessmentConfig",
    "check_limit",
]

# The verdict's reason when a footprint reaches where the map has no data: the risk there is
# unknown, so the mission is rejected (and scored with the map's largest density there).
OFF_MAP_REASON = "outside the hazard map"
# Physical limits of the assumptions: a GNSS-denied estimate drifts by hundreds of metres, no
# multirotor flies in a 25 m/s wind, and T, N bound each window's work.
MAX_UNCERTAINTY_M = 1000.0
MAX_WIND_M_S = 25.0
MAX_LOSS_PER_H = 3600.0
MAX_PERIOD_STEPS = 1000


def check_limit(
    name: str, value: float, limit: float, unit: str = "", *, allow_zero: bool = False
) -> None:
    """Refuse ``value`` outside ``(0, limit]`` (``[0, limit]`` with ``allow_zero``), naming
    the limit."""
    above_zero = value >= 0 if allow_zero else value > 0
    if not (math.isfinite(value) and above_zero and value <= limit):
        units = f" {unit}" if unit else ""
        raise BadInputError(f"{name} {value:g}{units} is outside the limits 0..{limit:g}{units}")


@dataclass(frozen=True)
class AssessmentConfig:
    """What an assessment assumes; every figure it reports depends on these."""

    threshold: float = 1e-3  # acceptable probability of any outcome per flight
    period_steps: int = 10  # N: 100 Hz model steps per risk step (0.1 s)
    horizon: int = 25  # T: risk steps per CONOPS window (the paper's 25)
    position_uncertainty_m: float = 5.0  # half-width of the (x, y) box at each window start
    loss_of_control_per_h: float = LOSS_OF_CONTROL_PER_H  # with a cause present; per airframe
    wind_m_s: tuple[float, float] = PAPER_WIND  # (north, east) for the wind cause
    # What each cause does (engine.cause_models): "city", the product's, is the sourced one
    # (GPS glitch, deficient rotor with saturation, Dryden gusts, see docs/engine.md); the
    # reproduction's experiments build the paper's "uniform" causes in the engine directly.
    hazard_model: HazardModelName = "city"
    causes: tuple[Cause, ...] = HAZARD_CAUSES
    primary_outcome: Outcome = Outcome.PERSON  # whose gain set is flown when a cause appears
    solve_gains: bool = True
    surrogate_degree: int = 3

    def __post_init__(self) -> None:
        if not 0 < self.threshold < 1:
            raise BadInputError(f"risk threshold must be in (0, 1), got {self.threshold}")
        if self.period_steps < 1 or self.horizon < 1:
            raise BadInputError(f"period_steps and horizon must be >= 1, got {self}")
        if self.hazard_model not in HAZARD_MODELS:
            raise BadInputError(
                f"unknown hazard model {self.hazard_model!r}; choose {', '.join(HAZARD_MODELS)}"
            )
        if not self.loss_of_control_per_h > 0:
            raise BadInputError(f"loss-of-control rate must be positive, got {self}")
        check_limit("position uncertainty", self.position_uncertainty_m, MAX_UNCERTAINTY_M, "m")
        wind_m_s = math.hypot(*self.wind_m_s)
        check_limit("wind speed", wind_m_s, MAX_WIND_M_S, "m/s", allow_zero=True)
        check_limit("loss-of-control rate", self.loss_of_control_per_h, MAX_LOSS_PER_H, "/h")
        check_limit("risk steps per window T", self.horizon, MAX_HORIZON)
        check_limit("model steps per risk step N", self.period_steps, MAX_PERIOD_STEPS)

    @property
    def risk_period_s(self) -> float:
        return self.period_steps * MODEL_DT_S

    @property
    def step_crash_probability(self) -> float:
        """``q``: probability of losing control within one risk period."""
        return loss_of_control_per_step(self.risk_period_s, self.loss_of_control_per_h)

"""The result of an assessment: per leg, cause and outcome, the verdict and the gain sets."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from prreach_gcs import __version__
from prreach_gcs.domain import MODEL_DT_S, Verdict
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.evaluation import Claim
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission.legs import Leg
from prreach_gcs.service.assessment_config import AssessmentConfig
from prreach_gcs.service.contributors import TOP_COUNT, Contributors, risk_contributors
from prreach_gcs.service.exposure import CauseCase, WindowTotals
from prreach_gcs.service.windows import Window, WindowPlan

__all__ = ["LegRisk", "MissionAssessment", "OfflineGainSet"]


@dataclass(frozen=True)
class LegRisk:
    """One line of an assessment's breakdown; ``leg=None`` means the whole mission."""

    cause: str
    outcome: str
    risk: float
    leg: int | None = None


@dataclass
class OfflineGainSet:
    """A PRR-offline solve for one cause and outcome, solved on the mission's riskiest window."""

    cause: Cause
    outcome: str
    K: np.ndarray
    claim: Claim  # on the exact map, over the window solved (engine.evaluation.Claim)
    window: int
    solve_time_s: float
    message: str
    risk_nominal_gains: float  # mission risk of this cause and outcome with K_nom
    risk: float  # ... with K (exact integration, re-checked on every window)
    windows_within_nominal: float  # fraction of windows no riskier than a hazard-free flight
    # Least rotor-command margin to saturation over the window solved (None: the hazard
    # model has no rotor limits); the linear reach set is the flight's only when >= 0.
    rotor_headroom_n: float | None = None

    @property
    def verified(self) -> bool:
        """Every exact step risk of the window solved meets its threshold, stable, and no
        rotor saturates over it (when the hazard model has rotor limits)."""
        headroom_ok = self.rotor_headroom_n is None or self.rotor_headroom_n >= 0.0
        return self.claim is Claim.MEETS_THRESHOLDS and headroom_ok

    def to_dict(self) -> dict[str, Any]:
        return {
            "cause": self.cause.value,
            "outcome": self.outcome,
            "K": self.K.tolist(),
            "verified": self.verified,
            "claim": self.claim.value,
            "window": self.window,
            "solve_time_s": self.solve_time_s,
            "message": self.message,
            "risk_nominal_gains": self.risk_nominal_gains,
            "risk": self.risk,
            "windows_within_nominal": self.windows_within_nominal,
            "rotor_headroom_n": self.rotor_headroom_n,
        }


@dataclass
class MissionAssessment:
    """The result: per leg, cause and outcome, the overall figures and the verdict."""

    config: AssessmentConfig
    mission_sha256: str
    map_name: str
    legs: list[Leg]
    windows: int
    # risks[gains][cause][outcome] -> per-leg risks; gains is "nominal" or "prr"
    leg_risks: dict[str, dict[Cause, dict[str, np.ndarray]]]
    gain_sets: list[OfflineGainSet] = field(default_factory=list)
    reason: str | None = None  # why the verdict is reject whatever the risk, if it is
    off_map_density: dict[str, float] = field(default_factory=dict)
    # For contributors: the mission's windows and, per cause and outcome, each window's
    # reductions of its exact step values with the scored gains; the frame the legs are in.
    plan: WindowPlan | None = field(default=None, repr=False)
    totals: dict[Cause, dict[str, WindowTotals]] = field(default_factory=dict, repr=False)
    frame: LocalFrame | None = field(default=None, repr=False)
    # For plots, drawn when asked: each cause's windows, flown with these gains.
    cases: dict[Cause, CauseCase] = field(default_factory=dict, repr=False)
    K_nominal: np.ndarray | None = field(default=None, repr=False)
    merge_area_loss: float = 0.0  # see prreach_gcs.engine.coalesce
    # Windows whose footprints leave the vehicle's geofence (service.fence_check); None: no
    # fence known (a mission file alone, or a vehicle without one).
    fence_breaches: list[dict[str, Any]] | None = None
    fence_reason: str | None = None  # set with fence_breaches when there are any: reject

    @property
    def mission_windows(self) -> list[Window]:
        """The windows as engine CONOPS, built when asked (the fence check walks them)."""
        plan = self.plan
        return [] if plan is None else [plan.window(i) for i in range(len(plan))]

    @cached_property
    def reach_polygons(self) -> dict[Cause, list[np.ndarray]]:
        """Footprint polygons (world x, y) mid-window and at each window's end, per cause,
        with the nominal gains."""
        if self.K_nominal is None:
            return {}
        return {cause: case.polygons(self.K_nominal) for cause, case in self.cases.items()}

    def contributors(self, top: int = TOP_COUNT) -> Contributors:
        """The legs, windows and map areas that carry most of the scored risk."""
        if self.plan is None:
            raise ValueError("an assessment without its windows has no contributors")
        return risk_contributors(self.legs, self.plan, self.totals, frame=self.frame, top=top)

    def cause_success(self, gains: str, cause: Cause) -> float:
        """``rho_c``: the leg risks of every outcome combined (the paper's sum over theta)."""
        per_outcome = self.leg_risks[gains][cause]
        return float(np.prod([np.prod(1.0 - risks) for risks in per_outcome.values()]))

    def success_probability(self, gains: str) -> float:
        return float(np.prod([self.cause_success(gains, c) for c in self.leg_risks[gains]]))

    @property
    def scored_gains(self) -> str:
        return "prr" if "prr" in self.leg_risks else "nominal"

    @property
    def risk(self) -> float:
        return 1.0 - self.success_probability(self.scored_gains)

    @property
    def verdict_reason(self) -> str | None:
        """Why the verdict is reject whatever the risk: ``reason`` and the fence's, if any."""
        reasons = [r for r in (self.reason, self.fence_reason) if r is not None]
        return "; ".join(reasons) if reasons else None

    @property
    def verdict(self) -> Verdict:
        if self.verdict_reason is not None or not self.risk <= self.config.threshold:
            return Verdict.REJECT
        return Verdict.ACCEPT

    def gain_set(self, cause: Cause, outcome: str | None = None) -> OfflineGainSet | None:
        outcome = outcome or self.config.primary_outcome
        for gain_set in self.gain_sets:
            if gain_set.cause is cause and gain_set.outcome == outcome:
                return gain_set
        return None

    def risk_rows(self) -> list[LegRisk]:
        """Per-leg and whole-mission rows of the breakdown, with the scored gains."""
        rows = []
        for cause, per_outcome in self.leg_risks[self.scored_gains].items():
            for outcome, risks in per_outcome.items():
                rows += [
                    LegRisk(cause.value, outcome, float(r), leg) for leg, r in enumerate(risks)
                ]
                rows.append(LegRisk(cause.value, outcome, float(1 - np.prod(1 - risks))))
        return rows

    def to_dict(self) -> dict[str, Any]:
        config = self.config
        return {
            "engine_version": __version__,
            "mission_sha256": self.mission_sha256,
            "map": self.map_name,
            "verdict": self.verdict.value,
            "reason": self.verdict_reason,
            "risk": self.risk,
            "success_probability": 1.0 - self.risk,
            "threshold": config.threshold,
            "scored_gains": self.scored_gains,
            "assumptions": {
                "dt_s": MODEL_DT_S,
                "risk_period_steps_N": config.period_steps,
                "risk_period_s": config.risk_period_s,
                "window_horizon_T": config.horizon,
                "windows": self.windows,
                "position_uncertainty_m": config.position_uncertainty_m,
                "loss_of_control_per_h": config.loss_of_control_per_h,
                "step_crash_probability": config.step_crash_probability,
                "wind_m_s": list(config.wind_m_s),
                "hazard_model": config.hazard_model,
                "cause_models": {
                    str(c): case.cause_model.describe() for c, case in self.cases.items()
                },
                "primary_outcome": config.primary_outcome,
                "off_map_density": self.off_map_density,
                "footprint_merge_max_relative_area_loss": self.merge_area_loss,
                "baseline_gains": "nominal LQR (engine.dynamics.lqr_gain, LQR_Q / LQR_R)",
            },
            "causes": {
                gains: {
                    cause.value: {
                        "success_probability": self.cause_success(gains, cause),
                        "outcomes": {
                            outcome: float(1 - np.prod(1 - risks))
                            for outcome, risks in per_outcome.items()
                        },
                    }
                    for cause, per_outcome in by_cause.items()
                }
                for gains, by_cause in self.leg_risks.items()
            },
            "legs": [self._leg_dict(leg) for leg in self.legs],
            "gain_sets": [gain_set.to_dict() for gain_set in self.gain_sets],
            "contributors": self.contributors().to_dict(),
            "fence_breaches": self.fence_breaches,
        }

    def _leg_dict(self, leg: Leg) -> dict[str, Any]:
        return {
            "index": leg.index,
            "item": leg.item,
            "command": leg.command,
            "start_time_s": leg.start_time_s,
            "duration_s": leg.duration_s,
            "start_ned_m": leg.start_ned_m.tolist(),
            "end_ned_m": leg.end_ned_m.tolist(),
            "risk": {
                gains: {
                    cause.value: {o: float(r[leg.index]) for o, r in per_outcome.items()}
                    for cause, per_outcome in by_cause.items()
                }
                for gains, by_cause in self.leg_risks.items()
            },
        }

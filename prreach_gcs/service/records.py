"""Persisting assessments: the mission, its assessment with the breakdown, the gain sets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prreach_gcs import __version__
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment
from prreach_gcs.store import Assessment, GainOrigin, GainSet, MissionRecord, RiskRow, Store

__all__ = ["StoredAssessment", "save_assessment", "stored_offline_sets"]


@dataclass(frozen=True)
class StoredAssessment:
    mission: MissionRecord
    assessment: Assessment
    gain_sets: list[GainSet]


def save_assessment(
    store: Store,
    assessment: MissionAssessment,
    mission_content: str,
    *,
    file_format: str = "plan",
    name: str | None = None,
    vehicle_id: int | None = None,
) -> StoredAssessment:
    """Store ``assessment`` of the mission whose file text is ``mission_content``."""
    mission = store.add_mission(mission_content, file_format=file_format, name=name)
    document = assessment.to_dict()
    record = store.add_assessment(
        mission.id,
        vehicle_id=vehicle_id,
        risk=assessment.risk,
        success_probability=1.0 - assessment.risk,
        threshold=assessment.config.threshold,
        verdict=assessment.verdict,
        engine_version=document["engine_version"],
        result=document,
        risks=[RiskRow(r.cause, r.outcome, r.risk, r.leg) for r in assessment.risk_rows()],
    )
    gain_sets = [
        store.add_gain_set(
            gain_set.K,
            origin=GainOrigin.OFFLINE,
            cause=gain_set.cause.value,
            outcome=gain_set.outcome,
            risk=gain_set.risk,
            assessment_id=record.id,
            vehicle_id=vehicle_id,
            details={
                "verified": gain_set.verified,
                "message": gain_set.message,
                "solve_time_s": gain_set.solve_time_s,
                "window": gain_set.window,
            },
        )
        for gain_set in assessment.gain_sets
    ]
    return StoredAssessment(mission, record, gain_sets)


def stored_offline_sets(
    store: Store, mission_id: int, config: AssessmentConfig, map_name: str
) -> dict[Cause, np.ndarray]:
    """The verified PRR-offline sets of the latest stored assessment of the mission, if it
    was made by this engine version on this map with the same assumptions; else none.

    What a restarted service flies for a hazard while it assesses the mission again.
    """
    record = store.latest_assessment(mission_id)
    if record is None:
        return {}
    result = record.result
    assumptions = result.get("assumptions", {})
    wanted = {
        "risk_period_steps_N": config.period_steps,
        "window_horizon_T": config.horizon,
        "position_uncertainty_m": config.position_uncertainty_m,
        "loss_of_control_per_h": config.loss_of_control_per_h,
        "wind_m_s": list(config.wind_m_s),
        "primary_outcome": config.primary_outcome,
    }
    if (result.get("map"), result.get("engine_version")) != (map_name, __version__) or any(
        assumptions.get(key) != value for key, value in wanted.items()
    ):
        return {}
    return {
        Cause(g.cause): np.array(g.matrix, dtype=float)
        for g in store.gain_sets(assessment_id=record.id)
        if g.outcome == config.primary_outcome and g.details.get("verified")
    }

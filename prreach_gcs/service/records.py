"""Persisting assessments: the mission, its assessment with the breakdown, the gain sets."""

from __future__ import annotations

from dataclasses import dataclass

from prreach_gcs.service.assessment import MissionAssessment
from prreach_gcs.store import Assessment, GainOrigin, GainSet, MissionRecord, RiskRow, Store

__all__ = ["StoredAssessment", "save_assessment"]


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

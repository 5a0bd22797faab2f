"""Persisting assessments: the mission, its assessment with the breakdown, the gain sets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from prreach_gcs import __version__
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, OfflineGainSet
from prreach_gcs.service.geometry import Artifacts
from prreach_gcs.store import Assessment, GainOrigin, GainSet, MissionRecord, RiskRow, Store
from prreach_gcs.store.submissions import complete_assessment, save_artifacts

__all__ = [
    "StoredAssessment",
    "complete_submission",
    "save_artifacts_of",
    "save_assessment",
    "stored_offline_sets",
]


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
    operator: str | None = None,
) -> StoredAssessment:
    """Store ``assessment`` of the mission whose file text is ``mission_content`` (submitted
    by organisation ``operator``, if any), with its gain sets: all in one transaction, so a
    crash never leaves an assessment without its sets (a restart would find none to fly)."""
    with store.transaction():
        mission = store.add_mission(mission_content, file_format=file_format, name=name)
        record = store.add_assessment(
            mission.id,
            vehicle_id=vehicle_id,
            operator=operator,
            threshold=assessment.config.threshold,
            **_figures(assessment),
        )
        return StoredAssessment(mission, record, _save_gain_sets(store, assessment, record))


def complete_submission(
    store: Store, assessment_id: int, assessment: MissionAssessment, artifacts: Artifacts
) -> Assessment:
    """Fill in queued assessment ``assessment_id`` (an API submission) with its result.

    The gain sets and artifacts go first and the status ``done`` last, so whoever sees
    ``done`` sees everything."""
    save_artifacts_of(store, assessment_id, artifacts)
    for gain_set in assessment.gain_sets:
        _save_gain_set(store, gain_set, assessment_id, vehicle_id=None)
    return complete_assessment(store, assessment_id, **_figures(assessment))


def save_artifacts_of(store: Store, assessment_id: int, artifacts: Artifacts) -> None:
    save_artifacts(store, assessment_id, geometry=artifacts.geometry, plot_png=artifacts.plot_png)


def _figures(assessment: MissionAssessment) -> dict[str, Any]:
    document = assessment.to_dict()
    return {
        "risk": assessment.risk,
        "success_probability": 1.0 - assessment.risk,
        "verdict": assessment.verdict,
        "engine_version": document["engine_version"],
        "result": document,
        "risks": [RiskRow(r.cause, r.outcome, r.risk, r.leg) for r in assessment.risk_rows()],
    }


def _save_gain_sets(
    store: Store, assessment: MissionAssessment, record: Assessment
) -> list[GainSet]:
    return [
        _save_gain_set(store, gain_set, record.id, vehicle_id=record.vehicle_id)
        for gain_set in assessment.gain_sets
    ]


def _save_gain_set(
    store: Store, gain_set: OfflineGainSet, assessment_id: int, *, vehicle_id: int | None
) -> GainSet:
    return store.add_gain_set(
        gain_set.K,
        origin=GainOrigin.OFFLINE,
        cause=gain_set.cause.value,
        outcome=gain_set.outcome,
        risk=gain_set.risk,
        assessment_id=assessment_id,
        vehicle_id=vehicle_id,
        details={
            "verified": gain_set.verified,
            "claim": gain_set.claim.value,
            "message": gain_set.message,
            "solve_time_s": gain_set.solve_time_s,
            "window": gain_set.window,
        },
    )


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
    same_model = assumptions.get("hazard_model", "uniform") == config.hazard_model
    if (
        (result.get("map"), result.get("engine_version")) != (map_name, __version__)
        or any(assumptions.get(key) != value for key, value in wanted.items())
        or not same_model
    ):
        return {}
    return {
        Cause(g.cause): np.array(g.matrix, dtype=float)
        for g in store.gain_sets(assessment_id=record.id)
        if g.outcome == config.primary_outcome and g.details.get("verified")
    }

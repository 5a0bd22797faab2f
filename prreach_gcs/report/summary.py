"""An assessment in a few lines: each cause's risk, the top hot spot, a lower-risk route."""

from __future__ import annotations

from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.mission import Mission
from prreach_gcs.service.assessment import MissionAssessment
from prreach_gcs.service.suggestion import suggest_mission

__all__ = ["assessment_lines"]


def assessment_lines(assessment: MissionAssessment, mission: Mission, named: NamedMap) -> list[str]:
    """Each cause's risk, the top hot spot, and what a lower-risk route would change."""
    document = assessment.to_dict()
    causes = document["causes"][assessment.scored_gains]
    lines = ["  risk per cause: " + ", ".join(
        f"{cause} {1 - entry['success_probability']:.3g}" for cause, entry in causes.items()
    )]  # fmt: skip
    areas = document["contributors"]["areas"]
    if areas:
        lines.append(f"  top hot spot: {areas[0]['label']}, {areas[0]['share']:.1%} of the risk")
    if named.frame is not None:
        suggestion = suggest_mission(mission, named.maps, named.frame, assessment.config)
        lines.append(f"  lower-risk route (assess --suggest): {suggestion.note()}")
    return lines

"""Route suggestions checked by the full assessment (planning on top of the service).

Each candidate is scored with the nominal gains (``solve_gains=False``): the PRR-offline
gains move a mission's risk by well under 1 % (docs/engine.md), and skipping their solves
keeps a search of several variants to one assessment's time each.  The caller assesses the
chosen variant with its own configuration for the figures it reports.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

from prreach_gcs.engine.hazard import HazardMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Mission
from prreach_gcs.planning import Suggestion, SuggestSettings, suggest_route
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission

__all__ = ["suggest_mission"]


def suggest_mission(
    mission: Mission,
    maps: Mapping[str, HazardMap],
    frame: LocalFrame,
    config: AssessmentConfig,
    *,
    settings: SuggestSettings | None = None,
) -> Suggestion:
    """The best lower-risk variant of ``mission`` under ``config``'s threshold."""
    scoring = replace(config, solve_gains=False)

    def risk(variant: Mission) -> float:
        return assess_mission(variant, maps, frame, config=scoring).risk

    return suggest_route(
        mission,
        maps,
        frame,
        risk,
        threshold=config.threshold,
        footprint_half_m=config.position_uncertainty_m,
        settings=settings,
    )

"""An assessment as GeoJSON (RFC 7946, WGS84 longitude/latitude): the mission's route and
every window's reach-set footprints per hazard cause; with its plot, the assessment's artifacts."""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any

import numpy as np

from prreach_gcs.engine.hazard import HazardMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.service.assessment import MissionAssessment

__all__ = ["assessment_artifacts", "assessment_geojson"]

DECIMALS = 7  # ~1 cm


def assessment_geojson(assessment: MissionAssessment, frame: LocalFrame) -> dict[str, Any]:
    """A FeatureCollection: one ``mission`` LineString, then ``footprint`` Polygons with
    ``cause``, ``window`` and ``stage`` (``mid`` or ``end`` of the window)."""
    route = np.array([leg.start_ned_m for leg in assessment.legs] + [assessment.legs[-1].end_ned_m])
    features: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": _lon_lat(frame, route)},
            "properties": {
                "kind": "mission",
                "verdict": assessment.verdict.value,
                "risk": assessment.risk,
            },
        }
    ]
    horizon = assessment.config.horizon
    stages = ["mid", "end"] if max(1, horizon // 2) != horizon else ["end"]
    for cause, polygons in assessment.reach_polygons.items():
        for index, vertices in enumerate(polygons):
            ring = _lon_lat(frame, np.vstack([vertices, vertices[:1]]))
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "Polygon", "coordinates": [ring]},
                    "properties": {
                        "kind": "footprint",
                        "cause": cause.value,
                        "window": index // len(stages),
                        "stage": stages[index % len(stages)],
                    },
                }
            )
    return {"type": "FeatureCollection", "features": features}


def assessment_artifacts(
    assessment: MissionAssessment, maps: Mapping[str, HazardMap], frame: LocalFrame
) -> tuple[dict[str, Any], bytes]:
    """The GeoJSON and the PNG plot (over the primary outcome's map) kept with an assessment."""
    from prreach_gcs.service.plot import plot_assessment  # matplotlib only where plots are made

    outcome = assessment.config.primary_outcome
    png = io.BytesIO()
    plot_assessment(assessment, maps[outcome], png, outcome=outcome)
    return assessment_geojson(assessment, frame), png.getvalue()


def _lon_lat(frame: LocalFrame, points_ned_m: np.ndarray) -> list[list[float]]:
    points = np.asarray(points_ned_m, dtype=float)
    down = points[:, 2] if points.shape[1] > 2 else np.zeros(len(points))
    wgs84 = frame.to_wgs84(points[:, 0], points[:, 1], down)
    return np.round(wgs84[:, [1, 0]], DECIMALS).tolist()

"""What an assessment looks like: GeoJSON (RFC 7946, WGS84 longitude/latitude) of the
mission's route and every window's reach-set footprints per hazard cause, and a PNG plot.

The plot comes from a :data:`PngRenderer` the caller passes in: drawing belongs to the layer
above the service (matplotlib), which the composition root (``serve``) hands down.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.service.assessment import MissionAssessment

__all__ = ["Artifacts", "PngRenderer", "assessment_artifacts", "assessment_geojson"]

DECIMALS = 7  # ~1 cm


PngRenderer = Callable[[MissionAssessment, NamedMap], bytes]


@dataclass(frozen=True)
class Artifacts:
    geometry: dict[str, Any]  # GeoJSON FeatureCollection
    plot_png: bytes | None  # None when no renderer was given


def assessment_artifacts(
    assessment: MissionAssessment, named: NamedMap, render_png: PngRenderer | None
) -> Artifacts:
    """GeoJSON and plot of ``assessment`` over map ``named`` (which must have a frame)."""
    if named.frame is None:
        raise ValueError(f"map {named.name!r} has no geographic frame")
    png = None if render_png is None else render_png(assessment, named)
    return Artifacts(assessment_geojson(assessment, named.frame), png)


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


def _lon_lat(frame: LocalFrame, points_ned_m: np.ndarray) -> list[list[float]]:
    points = np.asarray(points_ned_m, dtype=float)
    down = points[:, 2] if points.shape[1] > 2 else np.zeros(len(points))
    wgs84 = frame.to_wgs84(points[:, 0], points[:, 1], down)
    return np.round(wgs84[:, [1, 0]], DECIMALS).tolist()

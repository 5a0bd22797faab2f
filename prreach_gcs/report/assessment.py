"""A picture of an assessment: hazard map, mission legs and reach-set footprints per cause."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle

from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.report.maps import draw_map, to_plot_xy
from prreach_gcs.service.assessment import MissionAssessment

__all__ = ["assessment_png", "plot_assessment"]

CAUSE_COLOURS = {"rotor": "tab:blue", "sensor": "tab:green", "wind": "tab:cyan"}


def plot_assessment(
    assessment: MissionAssessment,
    hazard_map: HazardMap,
    path: str | Path | io.BytesIO,
    *,
    outcome: str,
    units: str = "m",
) -> None:
    """Write a PNG of ``outcome``'s map with the mission and its footprints to ``path``."""
    # A bare Figure (no pyplot): no global state, no display, safe in worker threads.
    fig = Figure(figsize=(8, 8))
    ax = fig.add_subplot()
    extent = _view(assessment, hazard_map)
    image = draw_map(ax, hazard_map, extent, ned=True, units=units)
    fig.colorbar(image, ax=ax, shrink=0.7, label=f"lambda ({outcome})")
    for cause, polygons in assessment.reach_polygons.items():
        colour = CAUSE_COLOURS.get(cause.value, "tab:gray")
        for index, vertices in enumerate(polygons):
            ax.add_patch(
                Polygon(
                    to_plot_xy(vertices, ned=True),
                    closed=True,
                    fill=False,
                    edgecolor=colour,
                    linewidth=0.6,
                    label=f"reach sets: {cause.value}" if index == 0 else None,
                )
            )
    _mark_hot_spots(ax, assessment)
    route = np.array(
        [leg.start_ned_m[:2] for leg in assessment.legs] + [assessment.legs[-1].end_ned_m[:2]]
    )
    ax.plot(*to_plot_xy(route, ned=True).T, "w--", linewidth=1.2, label="mission")
    ax.plot(*to_plot_xy(route[:1], ned=True).T, "wo", markeredgecolor="k", label="home")
    ax.set_title(
        f"{assessment.verdict.value}: risk {assessment.risk:.3g} "
        f"(threshold {assessment.config.threshold:.3g})"
    )
    ax.legend(loc="upper right", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _view(assessment: MissionAssessment, hazard_map: HazardMap) -> Bounds:
    """The mission's bounding box with a margin, kept inside a sensible neighbourhood."""
    points = np.vstack(
        [leg.start_ned_m[:2] for leg in assessment.legs]
        + [leg.end_ned_m[:2] for leg in assessment.legs]
        + [p for polygons in assessment.reach_polygons.values() for p in polygons]
    )
    low, high = points.min(axis=0), points.max(axis=0)
    pad = max(50.0, 0.15 * float((high - low).max()))
    return (low[0] - pad, high[0] + pad, low[1] - pad, high[1] + pad)


def _mark_hot_spots(ax, assessment: MissionAssessment) -> None:
    """Outline the map squares that carry the most risk, labelled with their share."""
    for area in assessment.contributors().areas:
        north, east = area.detail["center_ned_m"]
        half = area.detail["size_m"] / 2
        # Plot axes are (east, north): see maps.plot.to_plot_xy.
        ax.add_patch(
            Rectangle(
                (east - half, north - half),
                2 * half,
                2 * half,
                fill=False,
                edgecolor="red",
                linewidth=1.5,
                label="hot spots (share of risk)" if area.index == 0 else None,
            )
        )
        ax.annotate(f"{area.share:.0%}", (east + half, north + half), color="red", fontsize="small")


def assessment_png(assessment: MissionAssessment, named: NamedMap) -> bytes:
    """The PNG of :func:`plot_assessment` over the primary outcome's map of ``named``."""
    outcome = assessment.config.primary_outcome
    out = io.BytesIO()
    plot_assessment(assessment, named.maps[outcome], out, outcome=outcome)
    return out.getvalue()

"""Does the reach set stay inside the vehicle's geofence?  (Issue 15: fence with the mission.)

The allowed region is PX4's (and the sim's, :mod:`sim.geofence`): inside at least one
inclusion zone, if there are any, and in no exclusion zone.  A window *breaches* it when the
footprint of any of its risk steps ``0..T`` (a batch of windows at a time: fed by the
assessment's own exposure pass, :class:`FenceWatch`, or for an assessment made without its
fence by :meth:`CauseCase.footprint_batches`) leaves the allowed region:

- inclusion: the footprint must lie inside one zone (a circle: every vertex within the
  radius; a polygon: contained), or else inside their union, where circles are inscribed
  polygons of :data:`CIRCLE_SEGMENTS` per quarter (inside the circle: conservative);
- exclusion: the footprint must not meet the zone (a circle: the distance from its centre to
  the footprint polygon, exact; a polygon: intersection, exact).

Each footprint is the merged zonotope of :mod:`prreach_gcs.engine.coalesce`, which lies
within a step's *gap* (a proven bound, nanometres or zero) of the exact one: every test above
is made with that margin, so it is exact for the reach set as computed, and conservative.

What it covers: the reach set *at the risk steps* (every ``period_steps`` model steps,
0.1 s by default), each step's footprint whole.  Between two risk steps the vehicle's set is
not computed and so not checked: the claim is "at every risk step", not in continuous time.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link.fence import FenceZone
from prreach_gcs.service.assessment_result import MissionAssessment
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.exposure import CauseCase, FootprintSink

__all__ = [
    "Fence",
    "FenceBreach",
    "FenceWatch",
    "fence_breaches",
    "fence_line",
    "fence_reason",
    "plan_fence",
    "record_breaches",
]

CIRCLE_SEGMENTS = 16  # per quarter circle, for the union of several inclusion zones only
DEPTH_STEP_M = 0.25  # sampling of a footprint's overlap with an exclusion polygon
OUTSIDE_INCLUSION = "outside every inclusion zone"


@dataclass(frozen=True)
class FenceBreach:
    """One window whose footprints under ``cause`` leave the fence."""

    cause: str
    leg: int
    window: int
    start_time_s: float
    outside_m: float  # how far the footprints reach out of the allowed region (see Fence)
    zone: str  # "outside every inclusion zone" or "inside exclusion zone N": the farthest
    time_s: float  # the first risk step whose footprint leaves the fence
    steps: int  # how many of the window's risk steps do

    def to_dict(self) -> dict[str, Any]:
        return {"cause": self.cause, "leg": self.leg, "window": self.window,
                "start_time_s": self.start_time_s, "outside_m": self.outside_m,
                "zone": self.zone, "time_s": self.time_s, "steps": self.steps}  # fmt: skip


@dataclass(frozen=True)
class Zone:
    """A zone in a frame's north, east metres: a polygon, or a circle (centre point, radius)."""

    shape: shapely.Geometry
    radius_m: float | None = None

    @classmethod
    def of(cls, zone: FenceZone, frame: LocalFrame) -> Zone:
        if zone.center_deg is not None:
            north, east, _ = frame.to_ned(*zone.center_deg)
            return cls(shapely.Point(float(north), float(east)), zone.radius_m)
        lat, lon = np.array(zone.vertices_deg).T
        polygon = shapely.Polygon(frame.to_ned(lat, lon)[:, :2]).buffer(0)  # valid either way
        shapely.prepare(polygon)
        return cls(polygon)

    def inscribed(self) -> shapely.Geometry:
        """The zone, or for a circle the polygon inscribed in it."""
        if self.radius_m is None:
            return self.shape
        return self.shape.buffer(self.radius_m, quad_segs=CIRCLE_SEGMENTS)

    def contains(self, polygons: np.ndarray, vertices: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """Which footprints lie inside, by at least their gap."""
        if self.radius_m is not None:
            centre = np.array(self.shape.coords[0])
            far = np.linalg.norm(vertices - centre, axis=-1).max(axis=-1)
            return far <= self.radius_m - gap
        return _contains(self.shape, polygons, gap)

    def distances(self, vertices: np.ndarray) -> np.ndarray:
        """Each vertex's distance outside the zone (0 inside)."""
        if self.radius_m is not None:
            centre = np.array(self.shape.coords[0])
            return np.maximum(0.0, np.linalg.norm(vertices - centre, axis=-1) - self.radius_m)
        points = shapely.points(vertices.reshape(-1, 2))
        return shapely.distance(self.shape, points).reshape(vertices.shape[:-1])

    def depths(self, polygons: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """How deep each footprint (grown by its gap) reaches in: a circle's exactly, from its
        edge; a polygon's 0 for one that enters (sampled later, :func:`_sampled_depth`);
        ``-inf`` for one that stays out."""
        distance = shapely.distance(self.shape, polygons)
        if self.radius_m is not None:
            depth = self.radius_m + gap - distance
            return np.where(depth >= 0.0, depth, -np.inf)
        return np.where(distance <= gap, 0.0, -np.inf)


@dataclass(frozen=True)
class Fence:
    """A geofence's zones in a frame, and the tests of footprints against them."""

    inclusions: tuple[Zone, ...]
    exclusions: tuple[Zone, ...]

    @classmethod
    def build(cls, zones: Sequence[FenceZone], frame: LocalFrame) -> Fence:
        shapes = [(zone.inclusion, Zone.of(zone, frame)) for zone in zones]
        return cls(tuple(z for inside, z in shapes if inside),
                   tuple(z for inside, z in shapes if not inside))  # fmt: skip

    @property
    def labels(self) -> list[str]:
        """Names of the depth columns of :meth:`depths`."""
        return [OUTSIDE_INCLUSION] + [
            f"inside exclusion zone {n}" for n in range(len(self.exclusions))
        ]

    def depths(self, vertices: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """Per footprint ``(n, 2 g, 2)`` with gaps ``(n,)``: how far it leaves the allowed
        region, per column of :attr:`labels` (``-inf``: it does not)."""
        polygons = shapely.polygons(vertices)
        out = np.full((len(vertices), 1 + len(self.exclusions)), -np.inf)
        if self.inclusions:
            outside = ~self._inside(polygons, vertices, gap)
            if outside.any():
                distances = np.min(
                    [z.distances(vertices[outside]) for z in self.inclusions], axis=0
                )
                out[outside, 0] = distances.max(axis=-1) + gap[outside]
        for column, zone in enumerate(self.exclusions, start=1):
            out[:, column] = zone.depths(polygons, gap)
        return out

    def _inside(self, polygons: np.ndarray, vertices: np.ndarray, gap: np.ndarray) -> np.ndarray:
        inside = np.zeros(len(polygons), bool)
        for zone in self.inclusions:
            inside |= zone.contains(polygons, vertices, gap)
        rest = ~inside
        if len(self.inclusions) > 1 and rest.any():  # across zones: their union
            union = shapely.union_all([zone.inscribed() for zone in self.inclusions])
            shapely.prepare(union)
            inside[rest] = _contains(union, polygons[rest], gap[rest])
        return inside


class FenceWatch:
    """The breaches of a fence, gathered from the footprints of each cause's pass with the
    nominal gains (:meth:`sink`, one per cause)."""

    def __init__(self, zones: Sequence[FenceZone], frame: LocalFrame) -> None:
        self.fence = Fence.build(zones, frame)
        self._found: dict[Cause, list[FenceBreach]] = {}

    def sink(self, case: CauseCase) -> FootprintSink:
        """What takes ``case``'s footprint batches (:data:`FootprintSink`)."""
        found = self._found.setdefault(case.cause, [])

        def take(indices: np.ndarray, vertices: np.ndarray, gaps: np.ndarray) -> None:
            found.extend(_batch_breaches(case, self.fence, indices, vertices, gaps))

        return take

    def breaches(self) -> list[FenceBreach]:
        """Every (cause, window) that leaves the fence: cause by cause, in window order."""
        return [b for found in self._found.values() for b in sorted(found, key=lambda b: b.window)]


def fence_breaches(
    assessment: MissionAssessment, zones: Sequence[FenceZone], frame: LocalFrame
) -> list[FenceBreach]:
    """Every (cause, window) whose footprints with the nominal gains leave the fence ``zones``
    at some risk step (in time order per cause); empty when there is no fence.  A second
    pass over the footprints: for a fence known after the assessment (``assess_mission``'s
    ``fence`` checks on its own pass)."""
    if not zones or assessment.K_nominal is None:
        return []
    watch = FenceWatch(zones, frame)
    for case in assessment.cases.values():
        sink = watch.sink(case)
        for batch in case.footprint_batches(assessment.K_nominal):
            sink(*batch)
    return watch.breaches()


def record_breaches(assessment: MissionAssessment, breaches: Sequence[FenceBreach]) -> None:
    """Set ``assessment``'s fence breaches, and with any the verdict's reason: a breach
    rejects the mission (PX4 enforces the fence, ``GF_ACTION``)."""
    assessment.fence_breaches = [b.to_dict() for b in breaches]
    assessment.fence_reason = fence_reason(assessment.fence_breaches)


def fence_reason(breaches: Sequence[dict[str, Any]]) -> str | None:
    """The verdict's reason for ``breaches`` (``None``: there are none)."""
    return f"reach set leaves the geofence: {_summary(breaches)}" if breaches else None


def fence_line(breaches: Sequence[dict[str, Any]] | None) -> str | None:
    """The assessment summary's line about the fence (``None``: no fence known)."""
    if breaches is None:
        return None
    if not breaches:
        return "fence: every risk step's reach-set footprint stays inside the geofence"
    return f"fence: {_summary(breaches)}"


def _summary(breaches: Sequence[dict[str, Any]]) -> str:
    worst = max(breaches, key=lambda b: b["outside_m"])
    windows = len({b["window"] for b in breaches})
    return (
        f"{windows} window(s) leave it ({len(breaches)} cause x window); "
        f"the farthest {worst['outside_m']:.1f} m, {worst['zone']}, leg {worst['leg']} "
        f"window {worst['window']} at {worst['time_s']:.1f} s ({worst['cause']})"
    )


def plan_fence(text: str) -> list[FenceZone]:
    """The zones of a QGroundControl ``.plan``'s ``geoFence`` section (none without one, or
    for a WPL file, whatever its name).

    Raises :class:`BadInputError` for a section QGroundControl would not have written."""
    if not text.lstrip().startswith("{"):
        return []
    try:
        fence = json.loads(text).get("geoFence") or {}
        zones = [
            FenceZone(bool(p["inclusion"]), vertices_deg=tuple((float(a), float(b))
                      for a, b in p["polygon"]))
            for p in fence.get("polygons", [])
        ]  # fmt: skip
        for c in fence.get("circles", []):
            lat, lon = (float(v) for v in c["circle"]["center"])
            radius = float(c["circle"]["radius"])
            zones.append(FenceZone(bool(c["inclusion"]), center_deg=(lat, lon), radius_m=radius))
    except (AttributeError, KeyError, TypeError, ValueError) as error:
        raise BadInputError(f"the plan's geoFence does not read: {error!r}") from error
    if any(z.center_deg is None and len(z.vertices_deg) < 3 for z in zones):
        raise BadInputError("the plan's geoFence has a polygon of fewer than 3 vertices")
    return zones


def _batch_breaches(
    case: CauseCase, fence: Fence, indices: np.ndarray, vertices: np.ndarray, gaps: np.ndarray
) -> list[FenceBreach]:
    """The windows of one batch of ``case``'s footprints that leave ``fence``."""
    plan, labels = case.plan, fence.labels
    found = []
    w, steps = vertices.shape[:2]
    flat = vertices.reshape(w * steps, *vertices.shape[2:])
    depths = fence.depths(flat, np.tile(gaps, w)).reshape(w, steps, -1)
    for row in np.flatnonzero(np.isfinite(depths).any(axis=(1, 2))):
        window = int(indices[row])
        depth = _window_depths(fence, vertices[row], depths[row], gaps)
        column = int(np.argmax(depth))
        hits = np.flatnonzero(np.isfinite(depths[row]).any(axis=1))
        found.append(FenceBreach(
            Cause(case.cause).value, int(plan.leg[window]), window,
            float(plan.start_time_s[window]), float(depth[column]), labels[column],
            float(plan.start_time_s[window] + hits[0] * plan.period_s), len(hits),
        ))  # fmt: skip
    return found


def _window_depths(
    fence: Fence, vertices: np.ndarray, depths: np.ndarray, gaps: np.ndarray
) -> np.ndarray:
    """One window's depth per column: the deepest step's; an exclusion polygon's sampled over
    the union of the footprints that enter it."""
    out = depths.max(axis=0)
    for column, zone in enumerate(fence.exclusions, start=1):
        entering = np.isfinite(depths[:, column])
        if zone.radius_m is None and entering.any():
            footprints = shapely.union_all(shapely.polygons(vertices[entering]))
            out[column] = _sampled_depth(zone.shape, footprints) + float(gaps[entering].max())
    return out


def _contains(region: shapely.Geometry, polygons: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """Which ``polygons`` ``region`` contains with at least their ``gap`` to spare."""
    inside = shapely.contains(region, polygons)
    close = inside & (gap > 0)
    if close.any():
        inside[close] = shapely.distance(region.boundary, polygons[close]) >= gap[close]
    return inside


def _sampled_depth(exclusion: shapely.Geometry, footprints: shapely.Geometry) -> float:
    """The deepest point of ``footprints`` in ``exclusion``, from its edge (the overlap's
    vertices and a grid every :data:`DEPTH_STEP_M`: at most that much short)."""
    overlap = footprints.intersection(exclusion)
    if overlap.is_empty:
        return 0.0
    xmin, ymin, xmax, ymax = overlap.bounds
    gx, gy = np.meshgrid(np.arange(xmin, xmax + DEPTH_STEP_M, DEPTH_STEP_M),
                         np.arange(ymin, ymax + DEPTH_STEP_M, DEPTH_STEP_M))  # fmt: skip
    samples = shapely.points(np.concatenate([
        np.stack([gx.ravel(), gy.ravel()], axis=1), shapely.get_coordinates(overlap)
    ]))  # fmt: skip
    inside = samples[shapely.intersects(overlap, samples)]
    return float(np.max(shapely.distance(exclusion.boundary, inside), initial=0.0))

"""The fence check of the reach sets: which windows leave the fence, how far, and why; the
geofence of a QGroundControl ``.plan``."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import shapely

from prreach_gcs.domain import Verdict
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.engine.reach import footprints, reach_operators
from prreach_gcs.engine.zonotope import zonotope_polygon
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import FenceZone
from prreach_gcs.mission import Command, Home, Mission, MissionItem, format_plan
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.fence_check import (
    fence_breaches,
    fence_line,
    fence_reason,
    plan_fence,
    record_breaches,
)

FRAME = LocalFrame(39.9469, -75.1524, 0.0)
# Every cause from the same 5 m box (the uniform model), the geometry the tests work out by
# hand; under city the GPS glitch starts from 15 m (tests/service/test_exposure.py).
CONFIG = AssessmentConfig(period_steps=20, horizon=10, solve_gains=False, hazard_model="uniform")
MAPS = {"person": GridMap((-1000.0, 1000.0, -1000.0, 1000.0), np.full((4, 4), 0.1))}


def deg(north: float, east: float) -> tuple[float, float]:
    lat, lon, _ = FRAME.to_wgs84(north, east)
    return float(lat), float(lon)


def square(inclusion: bool, north: tuple[float, float], east: tuple[float, float]) -> FenceZone:
    corners = [(north[0], east[0]), (north[0], east[1]), (north[1], east[1]), (north[1], east[0])]
    return FenceZone(inclusion, vertices_deg=tuple(deg(n, e) for n, e in corners))


@pytest.fixture(scope="module")
def assessment():
    """Take off, 200 m north at 30 m, land: 5 m boxes about the reference."""

    def item(command: int, north: float, altitude_m: float) -> MissionItem:
        lat, lon = deg(north, 0)
        return MissionItem(command, latitude_deg=lat, longitude_deg=lon, altitude_m=altitude_m)

    items = [item(Command.NAV_TAKEOFF, 0, 30.0), item(Command.NAV_WAYPOINT, 200, 30.0),
             item(Command.NAV_LAND, 200, 0.0)]  # fmt: skip
    mission = Mission(Home(FRAME.lat_deg, FRAME.lon_deg, 0.0), tuple(items), 5.0)
    return assess_mission(mission, MAPS, FRAME, config=CONFIG), mission


def test_a_wide_fence_is_never_breached(assessment):
    found, _ = assessment
    assert fence_breaches(found, [square(True, (-100, 300), (-100, 100))], FRAME) == []
    assert fence_breaches(found, [], FRAME) == []


def test_the_windows_that_reach_past_an_edge_are_the_breaches(assessment):
    found, _ = assessment
    # The route runs along east = 0; the fence's west edge is 3 m away, inside the 5 m box.
    west = fence_breaches(found, [square(True, (-100, 300), (-3, 100))], FRAME)
    assert {b.window for b in west} == set(range(len(found.mission_windows)))
    assert all(b.zone == "outside every inclusion zone" for b in west)
    assert all(2.0 - 1e-6 <= b.outside_m < 10.0 for b in west)  # at least the box: 5 - 3 m
    # Only the far end: the fence stops 2 m past the turn.
    north = fence_breaches(found, [square(True, (-100, 202), (-100, 100))], FRAME)
    legs = {b.leg for b in north}
    assert legs and 0 not in legs  # the take-off leg (climb at home) is well inside
    ends = [w.conops.reference_xy[-1][0] for w in found.mission_windows]
    assert all(ends[b.window] > 150 for b in north)


def test_an_exclusion_circle_beside_the_route_is_entered(assessment):
    found, _ = assessment
    circle = FenceZone(False, center_deg=deg(100, 9), radius_m=6.0)  # 3 m from the route
    breaches = fence_breaches(found, [circle], FRAME)
    assert breaches and {b.zone for b in breaches} == {"inside exclusion zone 0"}
    assert max(b.outside_m for b in breaches) >= 2.0 - 0.25  # the 5 m box, 3 m off: 2 m in
    times = [found.mission_windows[b.window].start_time_s for b in breaches]
    # about 100 m north: 6 s of climb then 20 s at 5 m/s, within a window (2 s) either side
    assert all(18 < t < 32 for t in times), times
    far = FenceZone(False, center_deg=deg(100, 40), radius_m=6.0)
    assert fence_breaches(found, [far], FRAME) == []


def test_the_assessments_own_pass_finds_what_a_second_pass_does(assessment):
    """A fence given to the assessment is checked on its exposure pass: the same breaches,
    field for field, as a check afterwards, and the same risks (the fence adds a reason only)."""
    found, mission = assessment
    fences = [
        [square(True, (-100, 300), (-3, 100))],  # every window, west
        # kept: in the union of two inclusion zones, though the far end leaves the first
        [square(True, (-100, 202), (-100, 100)), square(True, (150, 300), (-100, 100))],
        [FenceZone(False, center_deg=deg(100, 9), radius_m=6.0), square(False, (50, 60), (-1, 1))],
        [square(True, (-100, 300), (-100, 100))],  # kept
    ]
    for zones in fences:
        checked = assess_mission(mission, MAPS, FRAME, config=CONFIG, fence=zones)
        after = [b.to_dict() for b in fence_breaches(found, zones, FRAME)]
        assert checked.fence_breaches == after
        assert checked.fence_reason == (fence_reason(after) if after else None)
        assert checked.risk == found.risk
        nominal = found.leg_risks["nominal"]
        assert all(
            np.array_equal(checked.leg_risks["nominal"][cause][outcome], risks)
            for cause, per_outcome in nominal.items()
            for outcome, risks in per_outcome.items()
        )
    assert [bool(fence_breaches(found, zones, FRAME)) for zones in fences] == [1, 0, 1, 0]


def test_a_plans_geofence_is_read_and_checked(assessment):
    _, mission = assessment
    document = json.loads(format_plan(mission))
    west = square(True, (-100, 300), (-3, 100))
    document["geoFence"]["polygons"] = [
        {"inclusion": True, "polygon": [list(v) for v in west.vertices_deg], "version": 1}
    ]
    document["geoFence"]["circles"] = [
        {"circle": {"center": list(deg(100, 40)), "radius": 6.0}, "inclusion": False,
         "version": 1}
    ]  # fmt: skip
    zones = plan_fence(json.dumps(document))
    assert zones[0].inclusion and len(zones[0].vertices_deg) == 4
    assert zones[1] == FenceZone(False, center_deg=deg(100, 40), radius_m=6.0)
    assert fence_line(None) is None
    unfenced = assess_mission(mission, MAPS, FRAME, config=CONFIG, fence=[])
    assert unfenced.fence_breaches is None and unfenced.to_dict()["fence_breaches"] is None
    fenced = assess_mission(mission, MAPS, FRAME, config=CONFIG, fence=zones)
    assert fenced.fence_breaches and fenced.to_dict()["fence_breaches"] == fenced.fence_breaches
    assert fence_line(fenced.fence_breaches).startswith("fence: ")
    assert "outside every inclusion zone" in fence_line(fenced.fence_breaches)
    assert (
        fence_line([]) == "fence: every risk step's reach-set footprint stays inside the geofence"
    )
    document["geoFence"]["polygons"][0]["polygon"] = [[1.0, 2.0]]
    with pytest.raises(BadInputError, match="fewer than 3"):
        plan_fence(json.dumps(document))
    with pytest.raises(BadInputError, match="geoFence"):
        plan_fence('{"geoFence": {"circles": [{"radius": 3}]}}')
    assert plan_fence(format_plan(mission)) == []
    assert plan_fence("QGC WPL 110\n") == []  # a waypoint file named .plan


def exact_footprints(found, cause):
    """Every risk step's footprint of every window, computed afresh from the engine (each
    window's own operators, every generator kept): ``(window, step, vertices)``."""
    case = found.cases[cause]
    D = case.model.A - case.model.B @ found.K_nominal
    for index in range(case.n_windows):
        conops = case.window(index).conops
        shapes = footprints(reach_operators(D, case.model.Bw, conops), conops)
        for step in range(conops.horizon + 1):
            yield index, step, zonotope_polygon(shapes.centers[step], shapes.generators[step])


def south_west_cut(reach_m: float) -> FenceZone:
    """The wide square with its south-west corner cut off where ``-(north + east) / sqrt 2``
    exceeds ``reach_m``."""
    cut = reach_m * np.sqrt(2.0)
    corners = [(300, -100), (300, 100), (-100, 100), (-100, 100 - cut), (100 - cut, -100)]
    return FenceZone(True, vertices_deg=tuple(deg(n, e) for n, e in corners))


def test_growth_between_the_kept_footprints_is_a_breach(assessment):
    """Climbing at home, the footprints grow past the start box and shrink again within the
    window (the closed loop contracts them only later): a fence edge 1 mm short of the
    farthest south-west any step's footprint reaches is breached, at that step, and one 1 mm
    beyond it is not.  (The hull of the start box, the halfway and the end footprints stops
    3 cm short of that step.)"""
    found, _ = assessment
    reach, cause, window, step = max(
        (float(-(v @ [1.0, 1.0]).min() / np.sqrt(2.0)), cause, w, s)
        for cause in found.cases
        for w, s, v in exact_footprints(found, cause)
    )
    assert 0 < step < found.plan.steps[window]  # neither end of its window
    breaches = fence_breaches(found, [south_west_cut(reach - 1e-3)], FRAME)
    (mine,) = [b for b in breaches if b.cause == cause.value and b.window == window]
    assert mine.outside_m == pytest.approx(1e-3, abs=1e-6)
    assert mine.time_s <= found.plan.start_time_s[window] + step * found.plan.period_s + 1e-9
    assert fence_breaches(found, [south_west_cut(reach + 1e-3)], FRAME) == []


@pytest.mark.parametrize("margin_m", [-1e-3, 1e-3])
def test_an_exclusion_circle_is_exact_to_the_millimetre(assessment, margin_m):
    """A 50 m circle east of the route whose edge is ``margin_m`` beyond (-: short of) the
    nearest any step's footprint comes: entered when it reaches 1 mm past that, not when it
    stops 1 mm short (an inscribed 64-gon is up to 6 cm inside a 50 m circle)."""
    found, _ = assessment
    centre = shapely.Point(100.0, 60.0)  # north, east
    nearest = min(
        centre.distance(shapely.Polygon(v))
        for cause in found.cases
        for _, _, v in exact_footprints(found, cause)
    )
    circle = FenceZone(False, center_deg=deg(100.0, 60.0), radius_m=nearest + margin_m)
    breaches = fence_breaches(found, [circle], FRAME)
    if margin_m < 0:
        assert breaches == []
    else:
        assert breaches and max(b.outside_m for b in breaches) == pytest.approx(1e-3, abs=1e-6)


def test_a_breach_rejects_the_mission_and_says_why(assessment):
    found, _ = assessment
    fresh = dataclasses.replace(found, fence_breaches=None, fence_reason=None)  # as assessed
    assert fresh.verdict is Verdict.ACCEPT and fresh.verdict_reason is None
    record_breaches(fresh, fence_breaches(found, [square(True, (-100, 300), (-3, 100))], FRAME))
    document = fresh.to_dict()
    assert fresh.verdict is Verdict.REJECT and document["verdict"] == "reject"
    assert document["reason"].startswith("reach set leaves the geofence: ")
    assert "outside every inclusion zone" in document["reason"]
    kept = fence_breaches(found, [square(True, (-100, 300), (-100, 100))], FRAME)
    record_breaches(fresh, kept)  # a fence it keeps
    assert fresh.fence_breaches == [] and fresh.verdict is Verdict.ACCEPT
    assert fresh.to_dict()["reason"] is None
    off_map = dataclasses.replace(fresh, reason="outside the hazard map")
    record_breaches(off_map, fence_breaches(found, [square(True, (-100, 300), (-3, 100))], FRAME))
    assert off_map.to_dict()["reason"].startswith(
        "outside the hazard map; reach set leaves the geofence: "
    )

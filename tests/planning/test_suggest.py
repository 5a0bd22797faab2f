"""Route suggestions: fixed points stay, the route stays in its corridor, risk goes down, and
the suggestion is a .plan that QGroundControl's format allows and our parser reads back."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely

from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Command, Home, Mission, MissionItem, load_mission, mission_legs
from prreach_gcs.mission.plan import FIXED_KEY, format_plan, parse_plan
from prreach_gcs.planning import SuggestSettings, is_movable, mission_gaps
from prreach_gcs.planning.route import square_means
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission
from prreach_gcs.service.suggestion import suggest_mission

FRAME = LocalFrame(39.9469, -75.1524, 0.0)
CONFIG = AssessmentConfig(period_steps=20, horizon=10, solve_gains=False, threshold=1e-4,
                          loss_of_control_per_h=1.0)  # fmt: skip
MISSIONS = Path(__file__).resolve().parents[2] / "missions"
GAP_EAST_M = 100.0  # where the hot band has its cold gap


def _item(north: float, east: float, command: int = Command.NAV_WAYPOINT, **kw) -> MissionItem:
    lat, lon, _ = FRAME.to_wgs84(north, east)
    return MissionItem(command, latitude_deg=float(lat), longitude_deg=float(lon),
                       altitude_m=kw.pop("altitude_m", 30.0), **kw)  # fmt: skip


def _mission() -> Mission:
    """Take off at home, a movable waypoint, a fixed drop 500 m north (2 s hold), RTL."""
    items = (
        _item(0, 0, Command.NAV_TAKEOFF),
        _item(250, 0, altitude_m=40.0),
        _item(500, 0, params=(2.0, 0.0, 0.0, math.nan), fixed=True),
        MissionItem(Command.NAV_RETURN_TO_LAUNCH, frame=2),
    )
    return Mission(Home(FRAME.lat_deg, FRAME.lon_deg, 0.0), items, 10.0)


def _band_map() -> dict[str, GridMap]:
    """lambda 0.5 in the band 200..300 m north, except a cold gap 80..120 m east; 0.01 else."""
    north = np.arange(-300, 800, 10.0) + 5  # cell centres
    east = np.arange(-400, 400, 10.0) + 5
    band = (north[:, None] > 200) & (north[:, None] < 300)
    gap = np.abs(east[None, :] - GAP_EAST_M) < 20
    values = np.where(band & ~gap, 0.5, 0.01)
    return {"person": GridMap((-300.0, 800.0, -400.0, 400.0), values.T)}


def test_fixed_and_movable_items():
    plan = load_mission(MISSIONS / "center_city_east_delivery.plan")
    movable = [i for i in range(len(plan.items)) if is_movable(plan.items, i)]
    assert movable == [1, 2, 3]  # take-off, the marked 5 s drop and RTL stay
    assert plan.items[4].fixed
    items = list(_mission().items)
    assert [is_movable(items, i) for i in range(4)] == [False, True, False, False]
    # a hold fixes a waypoint even unmarked, and so does a DO_ command acting after it
    held = replace(items[2], fixed=False)
    assert not is_movable([*items[:2], held, items[3]], 2)
    speed = MissionItem(Command.DO_CHANGE_SPEED, frame=2, params=(1.0, 3.0, -1.0, 0.0))
    assert not is_movable([items[0], items[1], speed, *items[2:]], 1)


def test_gaps_run_between_fixed_items():
    gaps = mission_gaps(_mission(), FRAME)
    assert [(g.start_item, g.end_item, g.movable) for g in gaps] == [(0, 2, (1,)), (2, 3, ())]
    np.testing.assert_allclose(gaps[0].route_xy, [[0, 0], [250, 0], [500, 0]], atol=1e-6)
    # RTL: back over home at the drop's altitude (its descent is not part of the gap)
    np.testing.assert_allclose(gaps[1].route_ned_m, [[500, 0, -30], [0, 0, -30]], atol=1e-6)


@pytest.fixture(scope="module")
def suggestion():
    return suggest_mission(_mission(), _band_map(), FRAME, CONFIG)


def test_route_goes_through_the_gap_and_risk_falls(suggestion):
    before = assess_mission(_mission(), _band_map(), FRAME, config=CONFIG)
    after = assess_mission(suggestion.best.mission, _band_map(), FRAME, config=CONFIG)
    assert suggestion.original.risk == pytest.approx(before.risk)
    assert suggestion.best.risk == pytest.approx(after.risk)
    assert after.risk < before.risk / 5
    assert suggestion.accepted == (after.risk <= CONFIG.threshold)
    assert suggestion.extra_distance_m > 0 and suggestion.extra_time_s > 0
    crossings = [
        leg.position_at(t)[1]
        for leg in mission_legs(suggestion.best.mission, FRAME)
        for t in np.linspace(0, leg.duration_s, 50)
        if 200 < leg.position_at(t)[0] < 300
    ]
    assert crossings and np.all(np.abs(np.array(crossings) - GAP_EAST_M) < 20)


def test_fixed_points_stay_and_the_route_stays_in_its_corridor(suggestion):
    original, best = _mission(), suggestion.best.mission
    kept = [item for item in best.items if item.command != Command.NAV_WAYPOINT or item.fixed]
    assert kept == [original.items[0], original.items[2], original.items[3]]
    assert best.items[0] == original.items[0] and best.items[-1] == original.items[-1]
    corridor = shapely.LineString([(0, 0), (250, 0), (500, 0)]).buffer(150 + 1e-6)
    for leg in mission_legs(best, FRAME):
        assert corridor.contains(shapely.LineString([leg.start_ned_m[:2], leg.end_ned_m[:2]]))
    altitudes = [i.altitude_m for i in best.items if i.command == Command.NAV_WAYPOINT]
    assert min(altitudes) >= 30.0 - 1e-6 and max(altitudes) <= 40.0 + 1e-6


def test_a_narrow_corridor_cannot_reach_the_gap_and_says_how_close_it_came():
    narrow = suggest_mission(_mission(), _band_map(), FRAME, CONFIG,
                             settings=SuggestSettings(corridor_m=50.0, spacing_m=10.0))  # fmt: skip
    corridor = shapely.LineString([(0, 0), (500, 0)]).buffer(50 + 1e-6)
    for leg in mission_legs(narrow.best.mission, FRAME):
        assert corridor.contains(shapely.LineString([leg.start_ned_m[:2], leg.end_ned_m[:2]]))
    assert not narrow.accepted
    ratio = f"{narrow.best.risk / CONFIG.threshold:.2f} x the threshold"
    assert ratio in narrow.note() and "no variant within 50 m" in narrow.note()
    # ... and what twice the corridor would buy: the 100 m one reaches the gap's edge
    assert narrow.wider is not None and narrow.wider.risk < narrow.best.risk
    assert "a 100 m corridor would reach" in narrow.note()
    assert narrow.to_dict()["wider_corridor"]["corridor_m"] == 100.0


def test_the_suggestion_is_a_plan_that_reads_back(suggestion):
    text = format_plan(suggestion.best.mission)
    document = json.loads(text)  # strict JSON: no NaN
    assert document["fileType"] == "Plan" and document["mission"]["version"] == 2
    items = document["mission"]["items"]
    assert all(i["type"] == "SimpleItem" and len(i["params"]) == 7 for i in items)
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    assert [i.get(FIXED_KEY, False) for i in items].count(True) == 1
    again = parse_plan(text)
    assert again.same_as(suggestion.best.mission)
    assert [i.fixed for i in again.items] == [i.fixed for i in suggestion.best.mission.items]


def test_the_fixed_mark_is_not_part_of_the_digest():
    marked = _mission()
    unmarked = replace(marked, items=tuple(replace(i, fixed=False) for i in marked.items))
    assert marked.digest() == unmarked.digest()


def test_a_mark_that_is_not_a_boolean_is_refused():
    document = json.loads(format_plan(_mission()))
    document["mission"]["items"][1][FIXED_KEY] = "yes"
    with pytest.raises(ValueError, match=rf"item 1.*{FIXED_KEY}.*true or false"):
        parse_plan(json.dumps(document), source="bad.plan")


def testsquare_means_on_a_grid_equal_the_exact_clipped_integrals():
    rng = np.random.default_rng(3)
    grid = GridMap((-50.0, 70.0, -30.0, 40.0), rng.random((7, 12)))
    centres = rng.uniform(-70, 90, size=(40, 2))  # some squares hang off the grid
    h = 6.5
    squares = centres[:, None, :] + np.array([(-h, -h), (h, -h), (h, h), (-h, h)])
    clipped = np.array([grid.integrate_polygon(s) for s in squares]) / (2 * h) ** 2
    np.testing.assert_allclose(square_means(grid, centres, h), clipped, atol=1e-12)

"""Where the risk comes from: shares of legs, windows, areas, causes and outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Command, Home, Mission, MissionItem
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission

FRAME = LocalFrame(39.9469, -75.1524, 0.0)
CONFIG = AssessmentConfig(
    period_steps=20, horizon=10, solve_gains=False, loss_of_control_per_h=360.0
)


def _mission() -> Mission:
    """Take off at home, fly 400 m north, then 400 m east, at 10 m/s."""

    def item(north: float, east: float, command: int) -> MissionItem:
        lat, lon, _ = FRAME.to_wgs84(north, east)
        return MissionItem(command, latitude_deg=float(lat), longitude_deg=float(lon),
                           altitude_m=30.0)  # fmt: skip

    items = (
        item(0, 0, Command.NAV_TAKEOFF),
        item(400, 0, Command.NAV_WAYPOINT),
        item(400, 400, Command.NAV_WAYPOINT),
    )
    return Mission(Home(FRAME.lat_deg, FRAME.lon_deg, 0.0), items, 10.0)


def _hot_square_map() -> GridMap:
    """lambda 0.01 everywhere, 0.5 in the 100 m square north 300..400, east 0..100."""
    values = np.full((20, 20), 0.01)  # 50 m cells over -500..500 both ways
    values[16:18, 10:12] = 0.5  # rows are east (y), columns north (x)
    return GridMap((-500.0, 500.0, -500.0, 500.0), values.T)


@pytest.fixture(scope="module")
def assessment():
    maps = {"person": _hot_square_map(), "building": GridMap((-500, 500, -500, 500),
                                                              np.full((2, 2), 0.02))}  # fmt: skip
    return assess_mission(_mission(), maps, FRAME, config=CONFIG)


def test_shares_of_every_partition_sum_to_one(assessment):
    everything = assessment.contributors(top=10_000)
    for part in (everything.legs, everything.windows, everything.areas):
        assert sum(c.share for c in part) == pytest.approx(1.0, abs=1e-12)
        assert sum(c.risk for c in part) == pytest.approx(assessment.risk, rel=1e-12)
    assert sum(everything.causes.values()) == pytest.approx(1.0, abs=1e-12)
    assert sum(everything.outcomes.values()) == pytest.approx(1.0, abs=1e-12)


def test_leg_shares_match_the_assessments_leg_risks(assessment):
    # A leg's share is its -log(survival) over the mission's, from the per-leg risks.
    log_survival = np.zeros(len(assessment.legs))
    for per_outcome in assessment.leg_risks["nominal"].values():
        for risks in per_outcome.values():
            log_survival += -np.log1p(-risks)
    expected = log_survival / log_survival.sum()
    for leg in assessment.contributors(top=10_000).legs:
        assert leg.share == pytest.approx(expected[leg.index], rel=1e-9)


def test_the_hot_square_is_the_top_area_and_its_leg_the_top_leg(assessment):
    top = assessment.contributors()
    hottest = top.areas[0]
    assert hottest.index == 0
    assert hottest.detail["center_ned_m"] == [350.0, 50.0]
    lat, lon, _ = FRAME.to_wgs84(350.0, 50.0)
    assert hottest.detail["latitude_deg"] == pytest.approx(float(lat))
    assert hottest.detail["longitude_deg"] == pytest.approx(float(lon))
    # The north leg (index 1) crosses the hot square along 100 m, the east leg only its corner.
    assert top.legs[0].index == 1
    assert [c.share for c in top.areas] == sorted((c.share for c in top.areas), reverse=True)
    assert len(top.areas) == 5


def test_a_cause_free_of_risk_gets_no_share():
    config = AssessmentConfig(period_steps=20, horizon=10, solve_gains=False,
                              causes=(Cause.ROTOR, Cause.SENSOR))  # fmt: skip
    empty = GridMap((-500, 500, -500, 500), np.zeros((2, 2)))
    result = assess_mission(_mission(), {"person": empty}, FRAME, config=config)
    top = result.contributors()
    assert result.risk == 0.0
    assert top.legs == [] and top.windows == [] and top.areas == []
    assert top.causes == {"rotor": 0.0, "sensor": 0.0}


def test_contributors_are_in_the_assessment_json(assessment):
    document = assessment.to_dict()["contributors"]
    assert document["area_size_m"] == 100.0
    assert document["legs"][0]["index"] == 1
    assert document["legs"][0]["risk"] == pytest.approx(
        assessment.risk * document["legs"][0]["share"]
    )
    assert set(document) >= {"causes", "outcomes", "legs", "windows", "areas", "method"}

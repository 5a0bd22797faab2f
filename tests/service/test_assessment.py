"""Mission windows and the pre-flight assessment, on small synthetic maps with known answers."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Command, Home, Mission, MissionItem, mission_legs
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission
from prreach_gcs.service.windows import mission_windows
from prreach_gcs.store import Verdict

FRAME = LocalFrame(39.9469, -75.1524, 0.0)
FAST = {"period_steps": 20, "horizon": 10, "solve_gains": False}


def item(north_m: float, east_m: float, altitude_m: float, command=Command.NAV_WAYPOINT):
    lat, lon, _ = FRAME.to_wgs84(north_m, east_m)
    return MissionItem(
        command=command, latitude_deg=float(lat), longitude_deg=float(lon), altitude_m=altitude_m
    )


def mission(*points: tuple[float, float], speed_m_s: float = 10.0) -> Mission:
    """Take off at the first point (home), then fly through the others at 30 m."""
    lat, lon, _ = FRAME.to_wgs84(*points[0])
    items = [
        item(*points[0], 30.0, Command.NAV_TAKEOFF),
        *(item(n, e, 30.0) for n, e in points[1:]),
    ]
    return Mission(Home(float(lat), float(lon), 0.0), tuple(items), speed_m_s)


def uniform(value: float) -> GridMap:
    return GridMap((-2000.0, 2000.0, -2000.0, 2000.0), np.full((4, 4), value))


MISSION = mission((0.0, 0.0), (100.0, 0.0), (100.0, 100.0))


def test_windows_follow_the_legs():
    legs = mission_legs(MISSION, FRAME)
    windows = mission_windows(legs, horizon=10, period_steps=20, position_uncertainty_m=5.0)
    for leg in legs:
        own = [w for w in windows if w.leg == leg.index]
        assert sum(w.conops.horizon for w in own) == math.ceil(leg.duration_s / 0.2 - 1e-9)
        assert all(w.conops.horizon <= 10 for w in own)
        assert own[0].start_time_s == pytest.approx(leg.start_time_s)
        assert np.allclose(own[0].conops.reference_xy[0], leg.start_ned_m[:2])
        last = own[-1].conops.reference_xy[-1]
        assert np.allclose(last, leg.end_ned_m[:2], atol=1e-9)  # clamped to the leg's end
        window = own[0]
        t = 3 * window.risk_period_s
        assert np.allclose(window.conops.reference_xy[3], leg.position_at(t)[:2])


def test_windows_need_a_position_uncertainty():
    with pytest.raises(ValueError, match="position uncertainty must be positive"):
        mission_windows(mission_legs(MISSION, FRAME), horizon=5, period_steps=5,
                        position_uncertainty_m=0.0)  # fmt: skip


def test_empty_map_is_zero_risk_and_accepted():
    result = assess_mission(
        MISSION, {"person": uniform(0.0)}, FRAME, config=AssessmentConfig(**FAST)
    )
    assert result.risk == 0.0 and result.verdict is Verdict.ACCEPT
    assert result.scored_gains == "nominal" and result.gain_sets == []


def test_uniform_map_gives_the_closed_form_risk():
    # Footprints lie inside a map of constant lambda, so p_k = lambda at every step and
    # a leg's risk is 1 - (1 - q lambda)^steps for each outcome.
    config = AssessmentConfig(**FAST, loss_of_control_per_h=3600.0, causes=(Cause.ROTOR,))
    maps = {"person": uniform(0.2), "building": uniform(0.5)}
    result = assess_mission(MISSION, maps, FRAME, config=config)
    q = config.step_crash_probability
    assert q == pytest.approx(1 - math.exp(-0.2))  # 1 loss per second, 0.2 s periods
    steps = [math.ceil(leg.duration_s / 0.2 - 1e-9) for leg in result.legs]
    for outcome, lam in (("person", 0.2), ("building", 0.5)):
        expected = [1 - (1 - q * lam) ** n for n in steps]
        got = result.leg_risks["nominal"][Cause.ROTOR][outcome]
        assert np.allclose(got, expected, rtol=1e-9)
    survive = np.prod([(1 - q * 0.2) ** n * (1 - q * 0.5) ** n for n in steps])
    assert result.success_probability("nominal") == pytest.approx(survive, rel=1e-9)
    assert result.risk == pytest.approx(1 - survive, rel=1e-9)


def test_risk_follows_the_hazard_under_the_route():
    # lambda = 1 only north of x = 50: the leg north, half inside, the leg east, all inside.
    grid = GridMap((-1900.0, 2000.0, -2000.0, 2000.0), np.array([[0.0, 1.0]]))
    result = assess_mission(MISSION, {"person": grid}, FRAME, config=AssessmentConfig(**FAST))
    climb, north, east = result.leg_risks["nominal"][Cause.ROTOR]["person"]
    assert climb == 0.0  # straight up over home, far south of the hazard
    assert 0 < north < east
    assert east / north == pytest.approx(2.0, rel=0.15)


def test_verdict_follows_the_threshold():
    maps = {"person": uniform(0.1)}
    low = assess_mission(MISSION, maps, FRAME, config=AssessmentConfig(**FAST, threshold=1e-9))
    high = assess_mission(MISSION, maps, FRAME, config=AssessmentConfig(**FAST, threshold=0.5))
    assert low.risk == pytest.approx(high.risk)
    assert (low.verdict, high.verdict) == (Verdict.REJECT, Verdict.ACCEPT)


def test_rows_and_json_cover_every_leg_cause_and_outcome():
    maps = {"person": uniform(0.1), "building": uniform(0.3)}
    result = assess_mission(MISSION, maps, FRAME, config=AssessmentConfig(**FAST))
    rows = result.risk_rows()
    assert len(rows) == 3 * 2 * (len(result.legs) + 1)
    assert {(r.cause, r.outcome) for r in rows if r.leg is None} == {
        (c, o) for c in ("rotor", "sensor", "wind") for o in ("person", "building")
    }
    document = json.loads(json.dumps(result.to_dict()))
    assert document["verdict"] == result.verdict.value
    assert document["assumptions"]["risk_period_steps_N"] == 20
    assert document["assumptions"]["window_horizon_T"] == 10
    assert len(document["legs"]) == len(result.legs)
    assert set(document["legs"][1]["risk"]["nominal"]) == {"rotor", "sensor", "wind"}


def test_offline_gain_sets_are_solved_and_rechecked():
    # A hazard patch beside the route: the gains can pull the footprints away from it.
    values = np.zeros((40, 40))
    values[:, 21:] = 1.0
    grid = GridMap((-100.0, 300.0, -200.0, 200.0), values)
    config = AssessmentConfig(period_steps=10, horizon=25, causes=(Cause.ROTOR,))
    result = assess_mission(mission((0.0, 0.0), (150.0, 0.0)), {"person": grid}, FRAME,
                            config=config)  # fmt: skip
    (gain_set,) = result.gain_sets
    assert gain_set.K.shape == (4, 12) and np.all(np.isfinite(gain_set.K))
    assert gain_set.cause is Cause.ROTOR and gain_set.outcome == "person"
    assert 0.0 <= gain_set.windows_within_nominal <= 1.0
    if gain_set.verified:
        assert result.scored_gains == "prr"
        assert gain_set.risk <= gain_set.risk_nominal_gains * (1 + 1e-6)
    else:
        assert gain_set.message


def test_the_rotor_offline_set_keeps_rotor_headroom_and_is_verified_under_city():
    """The linear reach set is the flight's only without saturation.  The deficient rotor's
    own LQR drives its weak rotor past 0..T_max from a 5 m box (-5.13 N); its reference gain
    under city keeps every command inside (engine.cause_models.reference_gain), so its
    PRR-offline set is verified with its headroom checked, and flies.  A set that saturates
    is still not verified."""
    values = np.zeros((40, 40))
    values[:, 21:] = 1.0
    grid = GridMap((-100.0, 300.0, -200.0, 200.0), values)
    config = AssessmentConfig(period_steps=10, horizon=25, causes=(Cause.ROTOR,),
                              hazard_model="city")  # fmt: skip
    result = assess_mission(mission((0.0, 0.0), (150.0, 0.0)), {"person": grid}, FRAME,
                            config=config)  # fmt: skip
    (gain_set,) = result.gain_sets
    assert gain_set.rotor_headroom_n is not None and gain_set.rotor_headroom_n >= 0
    assert gain_set.verified, gain_set.message
    assert result.scored_gains == "prr"
    assert result.to_dict()["assumptions"]["hazard_model"] == "city"
    saturating = replace(gain_set, rotor_headroom_n=-0.1)
    assert not saturating.verified


def test_missing_primary_outcome_and_empty_missions_are_refused():
    with pytest.raises(ValueError, match="primary outcome 'person' has no map"):
        assess_mission(MISSION, {"building": uniform(0.1)}, FRAME)
    still = Mission(MISSION.home, (), 5.0)
    with pytest.raises(ValueError, match="no leg"):
        assess_mission(still, {"person": uniform(0.1)}, FRAME)


@pytest.mark.parametrize(
    "config", [{"threshold": 0.0}, {"threshold": 1.0}, {"horizon": 0}, {"loss_of_control_per_h": 0}]
)
def test_invalid_config_is_refused(config):
    with pytest.raises(ValueError):
        AssessmentConfig(**config)


def test_a_route_that_leaves_the_map_is_rejected_with_the_reason():
    # The map ends 50 m north of home; the route flies 3 km further north.
    small = GridMap((-500.0, 50.0, -500.0, 500.0), np.zeros((2, 2)))
    far = mission((0.0, 0.0), (3000.0, 0.0))
    result = assess_mission(far, {"person": small}, FRAME, config=AssessmentConfig(**FAST))
    assert result.verdict is Verdict.REJECT and result.reason == "outside the hazard map"
    assert result.to_dict()["reason"] == "outside the hazard map"
    inside = assess_mission(MISSION, {"person": uniform(0.0)}, FRAME,
                            config=AssessmentConfig(**FAST))  # fmt: skip
    assert inside.reason is None and inside.to_dict()["reason"] is None


def test_risk_never_falls_as_the_position_box_grows_past_the_map():
    # Constant lambda: a box inside the map scores lambda; one that leaves it must not score
    # less for the area the map has no data on.
    maps = {"person": GridMap((-400.0, 400.0, -400.0, 400.0), np.full((4, 4), 0.1))}
    risks = [
        assess_mission(
            MISSION, maps, FRAME,
            config=AssessmentConfig(**FAST, causes=(Cause.ROTOR,), position_uncertainty_m=m),
        ).risk
        for m in (5.0, 50.0, 200.0, 290.0, 400.0, 900.0)
    ]  # fmt: skip
    assert all(b >= a * (1 - 1e-9) for a, b in itertools.pairwise(risks)), risks


@pytest.mark.parametrize(
    ("config", "pattern"),
    [
        ({"wind_m_s": (1e6, 0.0)}, r"wind speed 1e\+06 m/s is outside the limits 0..25 m/s"),
        ({"position_uncertainty_m": 5000.0}, r"position uncertainty 5000 m .* 0..1000 m"),
        ({"position_uncertainty_m": -1.0}, r"position uncertainty -1 m is outside"),
        ({"position_uncertainty_m": math.nan}, r"position uncertainty nan m is outside"),
        ({"horizon": 100000}, r"risk steps per window T 100000 is outside the limits 0..500"),
        ({"loss_of_control_per_h": math.inf}, r"loss-of-control rate inf /h is outside"),
    ],
)
def test_assumptions_beyond_physical_limits_are_refused(config, pattern):
    with pytest.raises(ValueError, match=pattern):
        AssessmentConfig(**config)

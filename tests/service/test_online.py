"""PRR-online from a point of the mission, on a synthetic map."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from prreach_gcs.engine.dynamics import Cause, WindModel
from prreach_gcs.engine.evaluation import Claim, evaluate_gain
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.mission import Mission
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission
from prreach_gcs.service.online import OnlinePlanner, OnlineSolver

from .test_assessment import FRAME, mission

MISSION = mission((0.0, 0.0), (200.0, 0.0), (200.0, 200.0))
# Hazard east of the first leg: a gain change can keep the footprints off it.
VALUES = np.zeros((40, 40))
VALUES[:, 21:] = 1.0
MAPS = {"person": GridMap((-100.0, 300.0, -200.0, 200.0), VALUES)}
CONFIG = AssessmentConfig(period_steps=10, horizon=25)
CITY = replace(CONFIG, hazard_model="city")


@pytest.fixture(scope="module")
def planner():
    return OnlinePlanner(MISSION, MAPS, FRAME, config=CONFIG)


def test_reference_follows_the_mission_clock(planner):
    takeoff, north, east = planner.legs
    assert np.allclose(planner.reference_at(0.0), takeoff.start_ned_m)
    assert np.allclose(planner.reference_at(north.start_time_s + 5.0), north.position_at(5.0))
    assert np.allclose(planner.reference_at(1e6), east.end_ned_m)


def test_locate_projects_onto_the_route(planner):
    takeoff, north, east = planner.legs
    # Over home, the altitude tells where the climb is.
    assert planner.locate(np.array([0.0, 0.0, -12.0])) == pytest.approx(takeoff.duration_s * 0.4)
    assert planner.locate(np.array([103.0, -4.0, -30.0])) == pytest.approx(
        north.start_time_s + 10.3, abs=1e-6
    )
    # The corner belongs to both legs; after_s picks the pass the vehicle is on.
    corner = np.array([200.0, 0.0, -30.0])
    assert planner.locate(corner, after_s=east.start_time_s + 1.0) == pytest.approx(
        east.start_time_s + 1.0
    )


def test_conops_starts_from_the_tracking_error(planner):
    error = np.zeros(12)
    error[:2] = [1.5, -2.0]
    problem = planner.conops(Cause.WIND, 12.0, error, (0.0, 9.0))
    assert np.allclose(problem.initial_set.center[:2], [1.5, -2.0])
    assert problem.horizon == 25 and problem.disturbance is not None
    assert np.allclose(problem.reference_xy[0], planner.reference_at(12.0)[:2])


@pytest.mark.parametrize("cause", [Cause.ROTOR, Cause.SENSOR, Cause.WIND])
def test_online_solve_gives_checked_gains(planner, cause):
    _, north, _ = planner.legs
    result = planner.solve(cause, time_s=north.start_time_s + 5.0, wind_ned_m_s=(0.0, 6.0))
    assert result.K.shape == (4, 12) and np.all(np.isfinite(result.K))
    solution = result.solution
    assert solution.result.risk_exact is not None  # re-checked on the exact map
    if result.verified:  # on the exact map, against thresholds computed on it (issue 11)
        assert solution.result.spectral_radius < 1.0
        tolerance = solution.check.tolerance
        assert np.all(solution.result.step_risk_exact <= solution.thresholds + tolerance)
    else:
        assert solution.explain()


def test_missionless_planner_is_refused():
    with pytest.raises(ValueError, match="no leg"):
        OnlinePlanner(Mission(MISSION.home, ()), MAPS, FRAME)


@pytest.mark.parametrize("cause", [Cause.ROTOR, Cause.WIND])
def test_risk_to_go_from_takeoff_is_the_assessments_and_shrinks_along_the_route(planner, cause):
    config = AssessmentConfig(period_steps=10, horizon=25, causes=(cause,), solve_gains=False)
    assessment = assess_mission(MISSION, MAPS, FRAME, config=config)
    (per_leg,) = assessment.leg_risks["nominal"][cause].values()
    whole = 1.0 - float(np.prod(1.0 - per_leg))
    assert whole > 0  # the route passes the hazard: the comparison is not 0 == 0
    risk = [planner.risk_to_go(cause, planner.K_nom, time_s=t) for t in (0.0, 30.0, 80.0)]
    assert risk[0] == pytest.approx(whole, rel=1e-9)
    assert risk[0] >= risk[1] >= risk[2] >= 0.0
    assert planner.risk_to_go(cause, planner.K_nom, time_s=planner.end_time_s + 1.0) == 0.0


@pytest.fixture(scope="module")
def city_planner():
    return OnlinePlanner(MISSION, MAPS, FRAME, config=CITY)


@pytest.mark.parametrize("cause", [Cause.ROTOR, Cause.SENSOR, Cause.WIND])
def test_online_requests_carry_the_cause_model_the_assessment_scored(city_planner, cause):
    """One cause model before takeoff and in flight: under city the request's matrices,
    reference LQR, disturbance and onset box are the assessment's for the same mission."""
    assessment = assess_mission(MISSION, MAPS, FRAME, config=replace(CITY, solve_gains=False))
    case = assessment.cases[cause]
    request = city_planner.request(cause, time_s=12.0)
    for name in ("A", "B", "Bw"):
        np.testing.assert_array_equal(getattr(request.cause_model.model, name),
                                      getattr(case.model, name))  # fmt: skip
    np.testing.assert_array_equal(request.K_lqr, case.K_lqr)
    np.testing.assert_array_equal(city_planner.K_lqr[cause], case.K_lqr)
    assert request.cause_model.rotor_limits is not None
    expected, got = case.window(0).conops, request.conops
    assert (got.disturbance is None) is (expected.disturbance is None)
    if expected.disturbance is not None:
        np.testing.assert_array_equal(got.disturbance.center, expected.disturbance.center)
        np.testing.assert_array_equal(got.disturbance.generators,
                                      expected.disturbance.generators)  # fmt: skip
    half_widths = np.abs(got.initial_set.generators).sum(axis=1)[:2]
    np.testing.assert_array_equal(half_widths, case.cause_model.onset_half_width_m)


def test_a_workers_solver_solves_on_the_requests_model(city_planner):
    """A worker's solver is built once, whatever the missions: the city rotor's solve is on
    the shipped model (its exact step risks are that model's), with its rotor headroom
    checked (a saturating solution carries no claim)."""
    _, north, _ = city_planner.legs
    request = city_planner.request(Cause.ROTOR, time_s=north.start_time_s + 5.0)
    solved = OnlineSolver(MAPS, replace(CONFIG, hazard_model="uniform")).solve(request)
    city = evaluate_gain(request.cause_model.model, request.conops, solved.K,
                         MAPS["person"], MAPS["person"])  # fmt: skip
    np.testing.assert_allclose(solved.solution.result.exact_steps, city.exact_steps, rtol=1e-9)
    assert solved.rotor_headroom_n is not None
    if solved.rotor_headroom_n < 0:
        assert solved.claim is Claim.NONE and not solved.verified
        assert "a rotor saturates" in solved.explain()
    else:
        assert solved.claim is solved.solution.claim


def test_the_measured_wind_is_the_mean_wind_where_the_vehicle_flies(city_planner):
    """Under city the configured wind is W20 (20 ft above ground); the vehicle measures the
    wind at its height, so the wind cause's mean disturbance is the measured wind's."""
    conops = city_planner.conops(Cause.WIND, 12.0, None, (0.0, 6.0))
    assert conops.disturbance is not None
    np.testing.assert_allclose(conops.disturbance.center, WindModel().mean(0.0, 6.0))

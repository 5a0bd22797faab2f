"""Streamed exact step risks: the same numbers as integrating every window on its own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from prreach_gcs.engine.dynamics import Cause, discrete_model, lqr_gain
from prreach_gcs.engine.hazard import GridMap, OffMapDensity
from prreach_gcs.engine.reach import footprints, reach_operators
from prreach_gcs.engine.risk import step_risk
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Command, Home, Mission, MissionItem, mission_legs
from prreach_gcs.service import windows
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.exposure import CauseCase, check_windows

FRAME = LocalFrame(39.9469, -75.1524, 0.0)
CONFIG = AssessmentConfig(period_steps=20, horizon=10, loss_of_control_per_h=360.0)
RNG = np.random.default_rng(3)
MAP = OffMapDensity(GridMap((-300.0, 300.0, -250.0, 350.0), RNG.uniform(0, 1, (23, 19))))


def _legs():
    def item(north: float, east: float, command: int = Command.NAV_WAYPOINT) -> MissionItem:
        lat, lon, _ = FRAME.to_wgs84(north, east)
        return MissionItem(command, latitude_deg=float(lat), longitude_deg=float(lon),
                           altitude_m=30.0)  # fmt: skip

    items = (item(0, 0, Command.NAV_TAKEOFF), item(170, 30), item(120, -140), item(-60, 20))
    return mission_legs(Mission(Home(FRAME.lat_deg, FRAME.lon_deg, 0.0), items, 9.0), FRAME)


def _window_by_window(case: CauseCase, K: np.ndarray) -> list[np.ndarray]:
    """The reference: each window's own CONOPS, footprints with every generator kept."""
    D = case.model.A - case.model.B @ K
    out = []
    for index in range(case.n_windows):
        conops = case.window(index).conops
        out.append(step_risk(footprints(reach_operators(D, case.model.Bw, conops), conops), MAP))
    return out


@pytest.mark.parametrize(
    ("cause", "hazard_model"),
    [(Cause.ROTOR, "uniform"), (Cause.WIND, "uniform"), (Cause.ROTOR, "city"),
     (Cause.SENSOR, "city"), (Cause.WIND, "city")],
)  # fmt: skip
def test_streamed_totals_are_the_window_by_window_risks(cause, hazard_model, monkeypatch):
    monkeypatch.setattr(windows, "BATCH_WINDOWS", 7)  # several batches per window length
    # (wind: the merged footprints' p_k agree with every generator's to rounding, 1e-15;
    # city: the glitch's 15 m onset set, the rotor's constant wrench, Dryden's box)
    legs = _legs()
    case = CauseCase(cause, legs, replace(CONFIG, hazard_model=hazard_model))
    K = lqr_gain(discrete_model(Cause.NONE))
    expected = _window_by_window(case, K)
    totals = case.totals(K, MAP)
    q = CONFIG.step_crash_probability
    assert len(set(case.plan.steps.tolist())) > 1  # legs end with shorter windows
    np.testing.assert_allclose(totals.p_sum, [p.sum() for p in expected], rtol=1e-12)
    np.testing.assert_allclose(totals.survival, [np.prod(1 - q * p) for p in expected], rtol=1e-14)
    np.testing.assert_allclose(
        totals.neg_log, [-np.log1p(-q * p).sum() for p in expected], rtol=1e-12
    )
    assert sum(totals.areas.values()) == pytest.approx(totals.neg_log.sum(), rel=1e-12)
    assert case.merge_area_loss <= 1e-13
    survive = np.ones(len(legs))
    for index, p in enumerate(expected):
        survive[case.plan.leg[index]] *= np.prod(1 - q * p)
    np.testing.assert_allclose(case.leg_risks(totals), 1 - survive, rtol=1e-12)


def test_the_check_against_the_calm_flight_is_per_window():
    legs = _legs()
    calm = CauseCase(Cause.NONE, legs, CONFIG, discrete_model(Cause.NONE))
    rotor = CauseCase(Cause.ROTOR, legs, CONFIG, plan=calm.plan)
    K_nom = lqr_gain(calm.model)
    (fraction,) = check_windows([(rotor, rotor.K_lqr)], calm, K_nom, MAP)
    ours, theirs = _window_by_window(rotor, rotor.K_lqr), _window_by_window(calm, K_nom)
    expected = np.mean([np.all(p <= r + 1e-12) for p, r in zip(ours, theirs, strict=True)])
    assert fraction == pytest.approx(expected, abs=1e-15)
    assert 0.0 < fraction < 1.0  # the test can tell windows apart
    kept = rotor.totals(rotor.K_lqr, MAP)  # the check's own pass, cached
    np.testing.assert_allclose(kept.p_sum, [p.sum() for p in ours], rtol=1e-12)


def test_risk_to_go_counts_the_windows_not_yet_finished():
    case = CauseCase(Cause.SENSOR, _legs(), CONFIG)
    K = case.K_lqr
    survival = case.totals(K, MAP).survival
    ends = case.plan.end_time_s
    middle = float(ends[len(ends) // 2])
    assert case.risk_to_go(K, MAP, 0.0) == pytest.approx(1 - np.prod(survival), rel=1e-12)
    assert case.risk_to_go(K, MAP, middle) == pytest.approx(
        1 - np.prod(survival[ends > middle + 1e-6]), rel=1e-12
    )
    assert case.risk_to_go(K, MAP, float(ends[-1])) == 0.0


def test_plan_references_are_the_legs_positions():
    legs = _legs()
    plan = windows.WindowPlan.build(legs, horizon=10, period_steps=20, position_uncertainty_m=5.0)
    for steps, indices in plan.batches(size=3):
        references = plan.references(indices, steps)
        for index, reference in zip(indices, references, strict=True):
            leg = legs[plan.leg[index]]
            times = (plan.first[index] + np.arange(steps + 1)) * plan.period_s
            expected = [leg.position_at(t)[:2] for t in times]
            np.testing.assert_array_equal(reference, expected)


def test_city_windows_must_hold_the_gps_glitchs_recovery():
    """The glitch recovers in ~1.5 s: a window of 1 s would restart it mid-recovery."""
    short = replace(CONFIG, hazard_model="city", period_steps=10, horizon=10)
    with pytest.raises(BadInputError, match="sensor cause lasts"):
        CauseCase(Cause.SENSOR, _legs(), short)
    case = CauseCase(Cause.SENSOR, _legs(), replace(CONFIG, hazard_model="city"))
    assert case.window(0).conops.initial_set.generators[:2].max() == 15.0
    uniform = CauseCase(Cause.SENSOR, _legs(), replace(short, hazard_model="uniform"))
    assert uniform.initial_set.generators.max() == CONFIG.position_uncertainty_m


def test_rotor_headroom_is_reported_only_with_rotor_limits():
    K = lqr_gain(discrete_model(Cause.NONE))
    city = CauseCase(Cause.ROTOR, _legs(), replace(CONFIG, hazard_model="city"))
    assert city.rotor_headroom_n(K) is not None
    uniform = replace(CONFIG, hazard_model="uniform")
    assert CauseCase(Cause.ROTOR, _legs(), uniform).rotor_headroom_n(K) is None

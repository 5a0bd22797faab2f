"""The hazard models per cause: each cause's onset set and horizon from its sources, the
deficient rotor's wrench, Dryden's intensities and the exact rotor headroom."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from prreach_gcs.domain import Cause
from prreach_gcs.engine.cause_models import (
    DEFICIENT_ROTOR_EFFECTIVENESS,
    EKF2_RESET_TIMEOUT_S,
    RotorLimits,
    cause_model,
    dryden_sigmas_m_s,
    gps_glitch_m,
    mean_wind_at_m_s,
    recovery_horizon_s,
    reference_gain,
    rotor_headroom_n,
    rotor_mixer,
)
from prreach_gcs.engine.dynamics import (
    VehicleParams,
    continuous_model,
    discrete_model,
    discretize,
    lqr_gain,
)
from prreach_gcs.engine.errors import ArgumentError
from prreach_gcs.engine.problem import position_box

NOMINAL = discrete_model(Cause.NONE)
K_NOM = lqr_gain(NOMINAL)


def test_gps_glitch_onset_is_the_gate_times_the_required_accuracy() -> None:
    # EKF2_GPS_P_GATE 5 SD x EKF2_REQ_EPH 3 m: the largest error fused before rejection.
    assert gps_glitch_m() == 15.0
    sensor = cause_model(Cause.SENSOR, "city")
    assert sensor.onset_half_width_m == 15.0
    assert np.array_equal(sensor.model.A, NOMINAL.A)  # a glitch moves the estimate, not A


def extent(steps: int, onset_m: float) -> float:
    """Largest x or y half-extent of the footprint ``steps`` model steps after onset."""
    D = NOMINAL.A - NOMINAL.B @ K_NOM
    generators = np.zeros((12, 2))
    generators[0, 0] = generators[1, 1] = onset_m
    moved = np.linalg.matrix_power(D, steps) @ generators
    return float(np.abs(moved[:2]).sum(axis=1).max())


def test_gps_glitch_horizon_is_the_first_time_back_inside_the_position_box() -> None:
    horizon = cause_model(Cause.SENSOR, "city", position_uncertainty_m=5.0).horizon_s
    assert horizon is not None and 0 < horizon < EKF2_RESET_TIMEOUT_S
    steps = round(horizon / NOMINAL.dt)
    assert extent(steps, 15.0) <= 5.0 < extent(steps - 1, 15.0)


def test_gps_glitch_horizon_is_capped_by_the_ekf2_reset_timeout() -> None:
    # An error the loop cannot bring back within 7 s: EKF2 resets to GNSS by then.
    assert recovery_horizon_s(NOMINAL, 1e9, 5.0, K_NOM) == EKF2_RESET_TIMEOUT_S
    assert recovery_horizon_s(NOMINAL, 5.0, 5.0, K_NOM) == 0.0  # already inside


def test_rotor_mixer_hovers_and_limits_are_thrust_to_weight_two() -> None:
    params = VehicleParams()
    limits = RotorLimits.of(params)
    weight = params.mass_kg * params.gravity_m_s2
    hover = limits.mixer @ np.full(4, limits.hover_thrust_n)
    assert np.allclose(hover, [weight, 0.0, 0.0, 0.0])
    assert limits.max_thrust_n == pytest.approx(7.3575)
    assert 4 * limits.max_thrust_n / weight == pytest.approx(2.0)
    # Opposite corners roll and pitch the same way; CCW and CW pairs cancel in yaw.
    G = rotor_mixer()
    assert np.allclose(G[1:3, 0], -G[1:3, 1]) and G[3, 0] == G[3, 1] == -G[3, 2]


def test_deficient_rotor_gives_sixty_percent_and_its_lost_wrench_is_a_constant() -> None:
    rotor = cause_model(Cause.ROTOR, "city")
    limits = rotor.rotor_limits
    assert limits is not None
    assert rotor.rotor_effectiveness.tolist() == [DEFICIENT_ROTOR_EFFECTIVENESS, 1, 1, 1]
    # At hover commands the airframe gets the mixed effective thrusts: the lost wrench.
    given = limits.mixer @ (rotor.rotor_effectiveness * limits.hover_thrust_n)
    lost = given - limits.mixer @ np.full(4, limits.hover_thrust_n)
    assert rotor.disturbance is not None and rotor.disturbance.generators.shape[1] == 0
    w0 = rotor.disturbance.center
    assert w0[2] == pytest.approx(-lost[0]) and np.allclose(w0[3:], lost[1:])
    assert w0[2] == pytest.approx(0.4 * limits.hover_thrust_n)  # 1.47 N of lift lost
    # Continuous B of the deficient rotor: the nominal B through G E G^-1.
    E = np.diag(rotor.rotor_effectiveness)
    nominal_B = continuous_model(Cause.NONE).B
    expected = nominal_B @ limits.mixer @ E @ np.linalg.inv(limits.mixer)
    u = np.array([0.3, 0.01, -0.02, 0.005])
    assert np.allclose(limits.saturate(u, E.diagonal()), limits.mixer @ E @ (
        limits.commands(u)) - limits.mixer @ np.full(4, limits.hover_thrust_n))  # fmt: skip
    deficient = discretize(replace(continuous_model(Cause.NONE), B=expected))
    assert np.allclose(rotor.model.B, deficient.B) and not np.allclose(expected, nominal_B)


def test_saturation_clips_commands_to_the_rotor_range() -> None:
    limits = RotorLimits.of(VehicleParams())
    ones = np.ones(4)
    big = np.array([100.0, 0.0, 0.0, 0.0])  # asks 25 N more per rotor
    assert np.allclose(limits.saturate(big, ones)[0], 4 * (limits.max_thrust_n - 3.67875))
    assert np.allclose(limits.saturate(-big, ones)[0], -4 * limits.hover_thrust_n)


def test_dryden_intensities_at_their_anchors() -> None:
    # sigma_w = 0.1 W20; sigma_u = sigma_v meet sigma_w at 1000 ft (isotropic above).
    su, sv, sw = dryden_sigmas_m_s(10.0, 1000 * 0.3048)
    assert sw == pytest.approx(1.0) and su == pytest.approx(1.0) and sv == su
    su_low, _, sw_low = dryden_sigmas_m_s(10.0, 60.0)
    assert sw_low == pytest.approx(1.0)
    assert su_low == pytest.approx(1.0 / (0.177 + 0.000823 * 60 / 0.3048) ** 0.4)
    assert mean_wind_at_m_s(3.0, 20 * 0.3048) == pytest.approx(3.0)  # W20 at 20 ft
    assert mean_wind_at_m_s(3.0, 60.0) == pytest.approx(
        3.0 * math.log(60 / 0.3048 / 2) / math.log(10)
    )


def test_city_wind_mean_and_box_follow_the_profile_and_intensities() -> None:
    wind = cause_model(Cause.WIND, "city", wind_m_s=(0.0, 3.0), altitude_m=60.0)
    assert wind.disturbance is not None
    drag = 0.1  # WindModel's
    assert wind.disturbance.center[1] == pytest.approx(drag * mean_wind_at_m_s(3.0, 60.0))
    half = np.abs(wind.disturbance.generators).sum(axis=1)
    su, _, sw = dryden_sigmas_m_s(3.0, 60.0)
    assert half[:3] == pytest.approx(3 * drag * np.array([su, su, sw]))


def test_uniform_is_the_papers_model() -> None:
    for cause in (Cause.ROTOR, Cause.SENSOR, Cause.WIND):
        uniform = cause_model(cause, "uniform", wind_m_s=(0.5, 3.1), position_uncertainty_m=5.0)
        assert np.array_equal(uniform.model.B, discrete_model(cause).B)
        assert uniform.onset_half_width_m == 5.0 and uniform.rotor_limits is None
    with pytest.raises(ArgumentError):
        cause_model(Cause.WIND, "suburb")  # type: ignore[arg-type]


def test_rotor_headroom_is_exact_over_every_model_step() -> None:
    """Sound and tight: the worst vertex of the initial box, flown step by step with the
    constant wrench, reaches the computed margin and no vertex goes beyond it."""
    rotor = cause_model(Cause.ROTOR, "city")
    limits, model = rotor.rotor_limits, rotor.model
    assert limits is not None and rotor.disturbance is not None
    initial = position_box(np.zeros(2), 5.0)
    headroom = rotor_headroom_n(model, K_NOM, limits, initial, rotor.disturbance, 25, 10)
    D = model.A - model.B @ K_NOM
    push = model.Bw @ rotor.disturbance.center
    least = math.inf
    for signs in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        x = initial.center + initial.generators @ np.array(signs, dtype=float)
        for _ in range(250):
            t = limits.commands(-K_NOM @ x)
            least = min(least, float(t.min()), float((limits.max_thrust_n - t).min()))
            x = D @ x + push
    assert least == pytest.approx(headroom, abs=1e-9)


def test_an_aggressive_gain_set_has_negative_headroom() -> None:
    rotor = cause_model(Cause.ROTOR, "city")
    assert rotor.rotor_limits is not None
    initial = position_box(np.zeros(2), 5.0)
    own = lqr_gain(rotor.model)  # the deficient rotor's own LQR drives the weak rotor hard
    assert rotor_headroom_n(rotor.model, own, rotor.rotor_limits, initial, rotor.disturbance,
                            25, 10) < 0  # fmt: skip
    assert rotor_headroom_n(rotor.model, K_NOM, rotor.rotor_limits, initial, rotor.disturbance,
                            25, 10) > 0  # fmt: skip


@pytest.mark.parametrize("cause", [Cause.ROTOR, Cause.SENSOR, Cause.WIND])
def test_the_reference_gain_is_the_least_weighted_lqr_that_keeps_rotor_headroom(cause) -> None:
    """The deficient rotor's LQR saturates; its reference gain keeps every command inside
    with the least input weight the bisection brackets (a margin of under 0.02 N, where a
    10 x R LQR still saturates and 20 x R has 0.11 N).  A cause whose LQR keeps headroom, and
    the uniform model, which has no rotor limits, keep their LQR."""
    modelled = cause_model(cause, "city")
    assert modelled.rotor_limits is not None
    initial = position_box(np.zeros(2), modelled.onset_half_width_m)
    K = reference_gain(modelled, 25, 10)
    headroom = rotor_headroom_n(modelled.model, K, modelled.rotor_limits, initial,
                                modelled.disturbance, 25, 10)  # fmt: skip
    assert headroom >= 0
    own = lqr_gain(modelled.model)
    if cause is Cause.ROTOR:
        assert headroom < 0.02 and not np.allclose(K, own)
    else:
        np.testing.assert_array_equal(K, own)
    uniform = cause_model(cause, "uniform")
    np.testing.assert_array_equal(reference_gain(uniform, 25, 10), lqr_gain(uniform.model))

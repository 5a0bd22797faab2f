"""The hover linearisation against DESIGN.md section 2, and its zero-order-hold discretisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from prreach_gcs.domain import MODEL_DT_S, Cause
from prreach_gcs.engine.dynamics import (
    N_INPUTS,
    N_STATES,
    ROTOR_EFFECTIVENESS,
    SENSOR_DRIFT,
    STATE_NAMES,
    VehicleParams,
    continuous_model,
    discrete_model,
    lqr_gain,
    spectral_radius,
)
from prreach_gcs.engine.errors import EngineError

S = {name: i for i, name in enumerate(STATE_NAMES)}
M, G, JX, JY, JZ = 1.5, 9.81, 0.02, 0.02, 0.04  # the paper's vehicle (DESIGN.md)


def expected_nominal() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """DESIGN.md's equations written out entry by entry."""
    A = np.zeros((12, 12))
    for position, velocity in (("x", "u"), ("y", "v"), ("z", "w")):
        A[S[position], S[velocity]] = 1.0  # position' = velocity
    for angle, rate in (("phi", "p"), ("theta", "q"), ("psi", "r")):
        A[S[angle], S[rate]] = 1.0  # angles' = rates
    A[S["u"], S["theta"]] = -G  # u' = -g theta
    A[S["v"], S["phi"]] = G  # v' = g phi
    B = np.zeros((12, 4))
    B[S["w"], 0] = -1.0 / M  # NED: more thrust climbs, w' = -df / m
    B[S["p"], 1], B[S["q"], 2], B[S["r"], 3] = 1 / JX, 1 / JY, 1 / JZ  # rates' = tau / J
    Bw = np.zeros((12, 6))
    Bw[S["u"], 0] = Bw[S["v"], 1] = Bw[S["w"], 2] = 1.0 / M  # forces / m into velocities
    Bw[S["p"], 3], Bw[S["q"], 4], Bw[S["r"], 5] = 1 / JX, 1 / JY, 1 / JZ  # torques / J
    return A, B, Bw


def test_the_paper_vehicle_parameters():
    params = VehicleParams()
    assert (params.mass_kg, params.gravity_m_s2) == (M, G)
    assert (params.jx_kg_m2, params.jy_kg_m2, params.jz_kg_m2) == (JX, JY, JZ)
    assert (N_STATES, N_INPUTS) == (12, 4)


def test_nominal_model_is_the_design_equations():
    A, B, Bw = expected_nominal()
    model = continuous_model(Cause.NONE)
    np.testing.assert_array_equal(model.A, A)
    np.testing.assert_array_equal(model.B, B)
    np.testing.assert_array_equal(model.Bw, Bw)
    assert model.dt is None


def test_hazard_causes_change_only_what_the_paper_says():
    A, B, Bw = expected_nominal()
    rotor, sensor, wind = (continuous_model(c) for c in (Cause.ROTOR, Cause.SENSOR, Cause.WIND))
    assert ROTOR_EFFECTIVENESS == 0.4 and SENSOR_DRIFT == 0.6
    np.testing.assert_array_equal(rotor.B, 0.4 * B)
    np.testing.assert_array_equal(rotor.A, A)
    drift = A.copy()
    drift[S["x"], S["x"]] = drift[S["y"], S["y"]] = 0.6
    np.testing.assert_array_equal(sensor.A, drift)
    np.testing.assert_array_equal(sensor.B, B)
    # Wind is an input of the disturbance set, not a change of the matrices.
    for matrix, expected in ((wind.A, A), (wind.B, B), (wind.Bw, Bw)):
        np.testing.assert_array_equal(matrix, expected)


def test_the_default_step_is_the_model_step():
    assert MODEL_DT_S == 0.01
    assert discrete_model(Cause.NONE).dt == MODEL_DT_S


@pytest.mark.parametrize("cause", list(Cause))
def test_zero_order_hold_matches_integrating_the_ode(cause):
    """One step from a random state under constant inputs and gusts, against an ODE solver."""
    rng = np.random.default_rng(3)
    x0, u, w = rng.normal(size=12), rng.normal(size=4), rng.normal(size=6)
    continuous, discrete = continuous_model(cause), discrete_model(cause, dt=0.05)

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return continuous.A @ x + continuous.B @ u + continuous.Bw @ w

    exact = solve_ivp(rhs, (0.0, 0.05), x0, rtol=1e-12, atol=1e-12).y[:, -1]
    stepped = discrete.A @ x0 + discrete.B @ u + discrete.Bw @ w
    np.testing.assert_allclose(stepped, exact, rtol=1e-9, atol=1e-11)


def test_a_thrust_step_climbs_as_newton_says():
    """df for one second from hover: w = -df t / m and z = -df t^2 / (2 m), exactly."""
    model = discrete_model(Cause.NONE)
    x = np.zeros(12)
    df = 0.3
    for _ in range(round(1.0 / MODEL_DT_S)):
        x = model.A @ x + model.B @ np.array([df, 0.0, 0.0, 0.0])
    assert x[S["w"]] == pytest.approx(-df / M, rel=1e-9)
    assert x[S["z"]] == pytest.approx(-df / (2 * M), rel=1e-9)
    assert np.allclose(np.delete(x, [S["w"], S["z"]]), 0.0)


@pytest.mark.parametrize("cause", list(Cause))
def test_each_causes_lqr_stabilises_it(cause):
    model = discrete_model(cause)
    K = lqr_gain(model)
    assert K.shape == (4, 12)
    assert spectral_radius(model.A - model.B @ K) < 1.0


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
def test_a_bad_step_is_a_value_error(dt):
    with pytest.raises(ValueError, match="dt must be a positive number of seconds") as caught:
        discrete_model(Cause.NONE, dt=dt)
    assert isinstance(caught.value, EngineError)


def test_lqr_needs_a_discrete_model():
    with pytest.raises(ValueError, match="needs a discrete model"):
        lqr_gain(continuous_model(Cause.NONE))

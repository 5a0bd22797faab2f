"""The airframe and navigator without sockets: shared model, gusts, gains, flight modes."""

from __future__ import annotations

import numpy as np
import pytest

from prreach_gcs.engine.cause_models import cause_model
from prreach_gcs.engine.dynamics import Cause, WindModel, discrete_model, lqr_gain
from prreach_gcs.link.ids import Command, LandedState, MissionState
from sim.flight import FlightMode, Leg, Navigator, NavItem
from sim.params import ParamStore, default_params
from sim.vehicle import Vehicle


@pytest.fixture
def vehicle() -> Vehicle:
    return Vehicle(np.random.default_rng(3), gust_steps=10, hazard_model="uniform")


@pytest.mark.parametrize("cause", list(Cause))
def test_uses_the_engine_model_for_every_cause(vehicle, cause) -> None:
    model = discrete_model(cause, 0.01)
    np.testing.assert_array_equal(vehicle.models[cause].A, model.A)
    np.testing.assert_array_equal(vehicle.models[cause].B, model.B)
    np.testing.assert_array_equal(vehicle.K, lqr_gain(discrete_model()))


def test_gusts_lie_in_the_wind_set_and_are_held(vehicle) -> None:
    vehicle.set_wind(1.0, -2.0)
    wind_set = WindModel().disturbance_set(1.0, -2.0)
    low = wind_set.center - wind_set.interval_half_widths()
    high = wind_set.center + wind_set.interval_half_widths()
    gusts = []
    for _ in range(200):
        vehicle.tick_wind()
        gusts.append(vehicle.gust.copy())
    gusts = np.array(gusts)
    assert np.all((gusts >= low - 1e-12) & (gusts <= high + 1e-12))
    changes = np.flatnonzero(np.any(np.diff(gusts, axis=0) != 0, axis=1)) + 1
    np.testing.assert_array_equal(changes, np.arange(10, 200, 10))


def test_gain_check_against_current_dynamics(vehicle) -> None:
    assert vehicle.check_gains(vehicle.K).ok
    assert not vehicle.check_gains(np.zeros((4, 12))).ok
    assert "non-finite" in vehicle.check_gains(np.full((4, 12), np.nan)).reason
    assert "shape" in vehicle.check_gains(np.zeros((3, 12))).reason
    vehicle.set_fault(Cause.ROTOR, True)
    assert vehicle.cause is Cause.ROTOR
    assert vehicle.check_gains(lqr_gain(discrete_model(Cause.ROTOR))).ok


@pytest.mark.parametrize("cause", [Cause.NONE, Cause.ROTOR, Cause.SENSOR])
def test_tracking_error_follows_the_engines_error_model(vehicle, cause) -> None:
    """About a hover reference far from home, e' = A e + B u + Bw w: the engine's model."""
    if cause is not Cause.NONE:
        vehicle.set_fault(cause, True)
    x_ref = np.zeros(12)
    x_ref[:3] = [400.0, -250.0, -30.0]
    vehicle.x = x_ref.copy()
    vehicle.x[:2] += [3.0, -2.0]
    vehicle.tick_wind()
    model = discrete_model(cause)
    error = vehicle.x - x_ref
    expected = model.A @ error - model.B @ vehicle.K @ error + model.Bw @ vehicle.gust
    vehicle.step(x_ref)
    np.testing.assert_allclose(vehicle.x - x_ref, expected, atol=1e-9)


def test_leg_reference_is_constant_velocity() -> None:
    leg = Leg(np.array([30.0, 40.0, -10.0]), 5.0)
    leg.begin(np.array([0.0, 0.0, -10.0]), 2.0)
    position, velocity, done = leg.reference(4.0)
    np.testing.assert_allclose(position, [6.0, 8.0, -10.0])
    np.testing.assert_allclose(velocity, [3.0, 4.0, 0.0])
    assert not done
    assert leg.reference(12.0)[2]


def _fly(nav: Navigator, seconds: float) -> None:
    for _ in range(int(seconds / 0.01)):
        nav.update(nav.t_s + 0.01)


def test_takeoff_hold_and_land_with_auto_disarm(vehicle) -> None:
    params = ParamStore(default_params(1, 10))
    texts: list[str] = []
    nav = Navigator(vehicle, params, lambda seq: None, lambda sev, text: texts.append(text))
    nav.takeoff_alt_m = 10.0
    nav.set_mode(FlightMode.TAKEOFF)
    nav.arm()
    assert not nav.landed
    _fly(nav, 15.0)
    assert nav.mode is FlightMode.HOLD
    assert vehicle.x[2] == pytest.approx(-10.0, abs=0.5)
    nav.set_mode(FlightMode.LAND)
    assert nav.landed_state is LandedState.LANDING
    _fly(nav, 30.0)
    assert nav.landed and not nav.armed
    assert "Disarmed by auto disarm on land" in texts


def test_mission_reaches_items_in_order(vehicle) -> None:
    params = ParamStore(default_params(1, 10))
    reached: list[int] = []
    nav = Navigator(vehicle, params, reached.append, lambda sev, text: None)
    nav.set_mission(
        [
            NavItem(0, Command.NAV_TAKEOFF, np.array([0.0, 0.0, -20.0])),
            NavItem(1, Command.DO_CHANGE_SPEED, speed_m_s=8.0),
            NavItem(2, Command.NAV_WAYPOINT, np.array([80.0, 0.0, -20.0]), acceptance_m=2.0),
            NavItem(3, Command.NAV_LAND, np.array([80.0, 0.0, -20.0])),
        ]
    )
    nav.set_mode(FlightMode.MISSION)
    nav.arm()
    _fly(nav, 90.0)
    assert reached == [0, 1, 2, 3]
    assert nav.mission.state is MissionState.COMPLETE
    assert nav.landed and not nav.armed
    assert vehicle.x[0] == pytest.approx(80.0, abs=2.0)


def test_city_rotor_fault_flies_the_engines_model_until_a_rotor_saturates() -> None:
    """Unclipped, the city sim's deficient rotor is the engine's ``B G E G^-1`` plus the lost
    hover wrench, step for step; far off the reference its commands clip at [0, T_max]."""
    vehicle = Vehicle(np.random.default_rng(3), gust_steps=10, hazard_model="city")
    vehicle.set_fault(Cause.ROTOR, True)
    engine = cause_model(Cause.ROTOR, "city")
    assert engine.disturbance is not None and engine.rotor_limits is not None
    x_ref = np.zeros(12)
    x_ref[:3] = [400.0, -250.0, -30.0]
    vehicle.x = x_ref.copy()
    vehicle.x[:2] += [0.5, -0.3]  # well inside the headroom
    for _ in range(50):
        error = vehicle.x - x_ref
        model = engine.model
        expected = (model.A - model.B @ vehicle.K) @ error + model.Bw @ engine.disturbance.center
        vehicle.step(x_ref)
        np.testing.assert_allclose(vehicle.x - x_ref, expected, atol=1e-9)
    vehicle.x[:2] += [200.0, 0.0]  # a huge error: the linear law asks far beyond the rotors
    limits = engine.rotor_limits
    commands = limits.commands(-vehicle.K @ (vehicle.x - x_ref))
    assert commands.max() > limits.max_thrust_n or commands.min() < 0.0
    before = vehicle.x.copy()
    vehicle.step(x_ref)
    nominal = vehicle.models[Cause.NONE]
    given = limits.saturate(-vehicle.K @ (before - x_ref), engine.rotor_effectiveness)
    np.testing.assert_allclose(vehicle.x, nominal.A @ before + nominal.B @ given, atol=1e-9)
    thrusts = limits.commands(given)  # what the airframe got, as rotor thrusts
    assert np.all(thrusts >= -1e-9) and np.all(thrusts <= limits.max_thrust_n + 1e-9)

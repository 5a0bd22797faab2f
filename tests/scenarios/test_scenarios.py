"""The scenarios: the paper's CONOPS, the Philadelphia ones and the city's model settings."""

from __future__ import annotations

import numpy as np
import pytest

from prreach_gcs.domain import MODEL_DT_S
from prreach_gcs.engine.dynamics import DEFAULT_DECAY_RATE_PER_S, LQR_Q
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.engine.problem import PAPER_PERIOD_STEPS
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.maps import load_map
from prreach_gcs.maps.philadelphia import PHILADELPHIA_HOME
from prreach_gcs.scenarios import PAPER_CONOPS, PHILADELPHIA_CONOPS, philadelphia_conops
from prreach_gcs.scenarios.settings import (
    CITY_DECAY_RATE_PER_S,
    CITY_LQR_Q,
    CITY_PERIOD_STEPS,
    LOSS_OF_CONTROL_PER_H,
    loss_of_control_per_step,
    scaled,
    scenario,
)


def test_the_paper_conops_is_section_v_c():
    assert PAPER_CONOPS.start_xy == (5.5, 6.0) and PAPER_CONOPS.initial_half_width == 1.0
    assert PAPER_CONOPS.target_xy == (0.0, 0.0) and PAPER_CONOPS.units == "map units"
    assert PAPER_CONOPS.distance == pytest.approx(np.hypot(5.5, 6.0))


def test_every_city_conops_flies_to_washington_square():
    frame = LocalFrame(*PHILADELPHIA_HOME)
    for conops in PHILADELPHIA_CONOPS:
        local = conops.local(frame)
        assert local.target_xy == pytest.approx((0.0, 0.0), abs=0.5)  # 4-decimal lat/lon
        assert local.units == "m" and local.initial_half_width == 25.0
        assert 300.0 < local.distance < 1000.0  # "a few hundred metres"


def test_city_conops_by_name():
    assert philadelphia_conops() is PHILADELPHIA_CONOPS[0]
    assert philadelphia_conops("old-city-to-washington-square") is PHILADELPHIA_CONOPS[1]
    with pytest.raises(KeyError, match="midtown-to-washington-square"):
        philadelphia_conops("nowhere")


def test_unknown_scenario_is_a_value_error():
    with pytest.raises(ValueError, match="choose 'paper' or 'philadelphia'"):
        scenario("mars")


def test_city_risk_period_and_loss_of_control():
    assert pytest.approx(2.4) == CITY_PERIOD_STEPS * MODEL_DT_S
    q = loss_of_control_per_step(CITY_PERIOD_STEPS * MODEL_DT_S)
    assert q == pytest.approx(1 - np.exp(-LOSS_OF_CONTROL_PER_H * 2.4 / 3600.0))


def test_scaled_map_and_loss_of_control():
    grid = GridMap((0.0, 1.0, 0.0, 1.0), np.full((2, 2), 0.5))
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert scaled(grid, 0.1).integrate_polygon(square) == pytest.approx(0.05)
    assert loss_of_control_per_step(3600.0) == pytest.approx(1 - np.exp(-0.01))


def test_each_scenario_has_its_own_settings(data_dir):
    paper = scenario("paper")
    assert paper.conops is PAPER_CONOPS and paper.period_steps == PAPER_PERIOD_STEPS
    assert paper.decay_rate_per_s == DEFAULT_DECAY_RATE_PER_S and paper.Q is LQR_Q
    city = scenario("philadelphia", data_dir=str(data_dir))
    raw = load_map("philadelphia", data_dir=str(data_dir))
    q = loss_of_control_per_step(CITY_PERIOD_STEPS * MODEL_DT_S)
    assert city.conops == philadelphia_conops().local(raw.frame)
    assert (city.period_steps, city.decay_rate_per_s) == (CITY_PERIOD_STEPS, CITY_DECAY_RATE_PER_S)
    assert city.Q is CITY_LQR_Q and city.R is paper.R and city.horizon == paper.horizon
    for outcome, weighted in city.named.maps.items():  # lambda weighted by a loss of control
        np.testing.assert_allclose(weighted.values, q * raw.maps[outcome].values)

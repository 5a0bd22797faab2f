"""Reach sets: soundness against simulated trajectories, and footprint structure."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import shapely

from prreach_gcs.engine.dynamics import (
    N_STATES,
    PAPER_WIND,
    WindModel,
    discrete_model,
    lqr_gain,
)
from prreach_gcs.engine.problem import position_box
from prreach_gcs.engine.reach import XY, Conops, footprints, reach_operators, reach_sets
from prreach_gcs.engine.risk import polygon_batch
from prreach_gcs.engine.zonotope import zonotope_polygon


def simulate(D, Bw, conops: Conops, n: int, rng: np.random.Generator) -> np.ndarray:
    """World (x, y) at every risk step of ``n`` closed-loop runs; gusts held one risk period."""
    X0, W = conops.initial_set, conops.disturbance
    half = n // 2  # half the runs start on vertices of X0 and take vertex gusts: the extremes
    x = np.vstack([X0.sample(half, rng, vertices=True), X0.sample(n - half, rng)])
    out = [x[:, :2] + conops.reference_xy[0]]
    for k in range(conops.horizon):
        if W is not None:
            gust = np.vstack([W.sample(half, rng, vertices=True), W.sample(n - half, rng)])
        for _ in range(conops.period_steps):
            x = x @ D.T + (0.0 if W is None else gust @ Bw.T)
        out.append(x[:, :2] + conops.reference_xy[k + 1])
    return np.stack(out)


@pytest.mark.parametrize("cause", ["none", "rotor", "sensor", "wind"])
def test_simulated_trajectories_stay_inside_every_footprint(cause):
    model = discrete_model(cause)
    D = model.A - model.B @ lqr_gain(model)
    W = WindModel().disturbance_set(*PAPER_WIND) if cause == "wind" else None
    conops = Conops.regulation(position_box(np.array([5.5, 6.0]), 1.0), np.zeros(2), 25, 8, W)
    fp = footprints(reach_operators(D, model.Bw, conops), conops)
    batch = polygon_batch(fp.centers, fp.generators)
    points = simulate(D, model.Bw, conops, 3000, np.random.default_rng(1))
    for k in range(conops.horizon + 1):
        polygon = shapely.Polygon(batch.vertices[k]).buffer(1e-9)
        inside = shapely.contains_xy(polygon, points[k, :, 0], points[k, :, 1])
        assert inside.all(), f"step {k}: {np.count_nonzero(~inside)} of 3000 runs outside"


def test_wind_footprint_is_tight():
    """Vertex gusts reach close to the footprint's extent (it is exact, not a loose bound)."""
    model = discrete_model("wind")
    D = model.A - model.B @ lqr_gain(model)
    W = WindModel().disturbance_set(*PAPER_WIND)
    conops = Conops.regulation(position_box(np.array([5.5, 6.0]), 1.0), np.zeros(2), 10, 8, W)
    fp = footprints(reach_operators(D, model.Bw, conops), conops)
    points = simulate(D, model.Bw, conops, 4000, np.random.default_rng(2))[-1]
    half_width = np.abs(fp.generators[-1]).sum(axis=1)
    reached = np.abs(points - fp.centers[-1]).max(axis=0)
    assert np.all(reached <= half_width + 1e-9)
    assert np.all(reached >= 0.8 * half_width)


def test_full_state_reach_sets_contain_simulated_states_and_reduce_soundly():
    model = discrete_model("wind")
    D = model.A - model.B @ lqr_gain(model)
    W = WindModel().disturbance_set(*PAPER_WIND)
    conops = Conops.regulation(position_box(np.array([5.5, 6.0]), 1.0), np.zeros(2), 4, 8, W)
    exact = reach_sets(D, model.Bw, conops)
    reduced = reach_sets(D, model.Bw, conops, max_order=1.5)
    assert exact[-1].n_generators == 2 + 4 * 6
    assert reduced[-1].n_generators <= 18
    rng = np.random.default_rng(3)
    x = conops.initial_set.sample(30, rng, vertices=True)
    for _ in range(conops.horizon):
        gust = W.sample(30, rng, vertices=True)
        for _ in range(conops.period_steps):
            x = x @ D.T + gust @ model.Bw.T
    assert exact[-1].contains(x, tol=1e-7).all()
    assert reduced[-1].contains(x, tol=1e-7).all()


def test_footprints_match_full_state_projection():
    model = discrete_model("wind")
    D = model.A - model.B @ lqr_gain(model)
    W = WindModel().disturbance_set(*PAPER_WIND)
    conops = Conops.regulation(position_box(np.array([5.5, 6.0]), 1.0), np.zeros(2), 6, 8, W)
    fp = footprints(reach_operators(D, model.Bw, conops), conops)
    for k, z in enumerate(reach_sets(D, model.Bw, conops)):
        projected = z.project()
        np.testing.assert_allclose(
            fp.centers[k], projected.center + conops.reference_xy[k], atol=1e-12
        )
        # Same generators up to order (gusts are listed newest-first in footprints), so the
        # same polygon.
        mine = zonotope_polygon(fp.centers[k], fp.generators[k][:, : projected.n_generators])
        theirs = zonotope_polygon(fp.centers[k], projected.generators)
        assert shapely.Polygon(mine).symmetric_difference(shapely.Polygon(theirs)).area < 1e-12


def test_operators_of_a_loop_that_overflows_say_so_without_a_warning():
    model = discrete_model("none")
    conops = Conops.regulation(position_box(np.array([5.5, 6.0]), 1.0), np.zeros(2), 25, 10)
    stable = model.A - model.B @ lqr_gain(model)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning fails the test
        # Spectral radius 20: Phi = D^10, and 20^(10 k) passes 1e308 before k = 25.
        diverging = reach_operators(20.0 * np.eye(N_STATES), model.Bw, conops)
        kept = reach_operators(stable, model.Bw, conops)
    assert diverging.diverged and not np.isfinite(diverging.M[-1]).all()
    assert np.isfinite(diverging.M[10]).all()  # the first steps are still numbers
    assert not kept.diverged
    power = np.linalg.matrix_power(kept.phi, conops.horizon)
    np.testing.assert_allclose(kept.M[-1], XY @ power, rtol=1e-9, atol=1e-15)

"""Footprint polygons and areas (McMullen against shapely) and the risk aggregation of eq. 7."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.engine.polygon import closed, edge_normals
from prreach_gcs.engine.reach import Footprints
from prreach_gcs.engine.risk import (
    polygon_batch,
    risk_to_go,
    step_risk,
    success_probability,
    total_risk,
)
from prreach_gcs.engine.zonotope import zonotope_area


def mcmullen(generators: np.ndarray) -> float:
    """4 sum_{i<j} |det(g_i, g_j)|, written out."""
    g = generators.shape[1]
    return 4.0 * sum(
        abs(np.linalg.det(generators[:, [i, j]])) for i in range(g) for j in range(i + 1, g)
    )


@pytest.fixture
def batch_inputs() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    return rng.normal(size=(40, 2)), rng.normal(size=(40, 2, 5))


def test_footprint_areas_agree_with_mcmullen_and_shapely(batch_inputs):
    centers, generators = batch_inputs
    batch = polygon_batch(centers, generators)
    for k in range(len(centers)):
        polygon = Polygon(batch.vertices[k])
        assert polygon.is_valid and polygon.convex_hull.equals(polygon)  # convex, simple
        assert batch.areas[k] == pytest.approx(polygon.area, rel=1e-12)
        assert batch.areas[k] == pytest.approx(mcmullen(generators[k]), rel=1e-12)
        assert zonotope_area(generators[k]) == pytest.approx(polygon.area, rel=1e-12)
        assert polygon.centroid.coords[0] == pytest.approx(tuple(centers[k]), abs=1e-9)


def test_the_footprint_is_the_zonotope_hull_of_its_corners(batch_inputs):
    centers, generators = batch_inputs
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 5)).reshape(5, -1)  # every b in {-1, 1}^5
    batch = polygon_batch(centers[:3], generators[:3])
    for k in range(3):
        points = centers[k][:, None] + generators[k] @ corners
        hull = Polygon(points.T).convex_hull
        assert Polygon(batch.vertices[k]).symmetric_difference(hull).area < 1e-9


def test_edge_normals_point_out_with_the_edge_length():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])  # counter-clockwise
    normals = edge_normals(square)
    np.testing.assert_allclose(normals, [[0, -2], [2, 0], [0, 2], [-2, 0]])
    np.testing.assert_array_equal(closed(square)[-1], square[0])


def test_step_risk_of_a_uniform_map_is_its_density():
    """p_k = integral of lambda over F(k) / area(F(k)): a constant lambda gives lambda."""
    grid = GridMap((-50.0, 50.0, -50.0, 50.0), np.full((10, 10), 0.02))
    rng = np.random.default_rng(5)
    fp = Footprints(rng.uniform(-5, 5, (6, 2)), rng.normal(size=(6, 2, 3)), 3, 0)
    np.testing.assert_allclose(step_risk(fp, grid), 0.02, rtol=1e-9)


def test_step_risk_is_the_mean_density_over_the_footprint():
    values = np.array([[0.0, 0.1], [0.3, 0.0]])  # rows from low y to high y
    grid = GridMap((0.0, 2.0, 0.0, 2.0), values)
    # Risk steps are k = 1..T (the initial set is not scored).  A unit square centred on
    # (1.5, 0.5) lies in the cell of value 0.1 only; one centred on (1, 1) covers a quarter of
    # each cell, mean 0.1; one on (0.5, 1.5) lies in the 0.3 cell.
    generators = np.array([[[0.5, 0.0], [0.0, 0.5]]] * 4)
    centers = np.array([[0.5, 0.5], [1.5, 0.5], [1.0, 1.0], [0.5, 1.5]])
    fp = Footprints(centers, generators, 2, 0)
    np.testing.assert_allclose(step_risk(fp, grid), [0.1, 0.1, 0.3], rtol=1e-12)


def test_success_probability_total_risk_and_risk_to_go():
    p = np.array([0.1, 0.2, 0.0, 0.5])
    assert success_probability(p) == pytest.approx(0.9 * 0.8 * 1.0 * 0.5)
    assert total_risk(p) == pytest.approx(1 - 0.36)
    np.testing.assert_allclose(risk_to_go(p), [1 - 0.36, 1 - 0.4, 1 - 0.5, 1 - 0.5])
    assert risk_to_go(p)[0] == pytest.approx(total_risk(p))
    assert total_risk(np.zeros(5)) == 0.0

"""Hazard maps: exact integrals by clipping, point values, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from prreach_gcs.engine.errors import DimensionError, GeometryError, NonFiniteError
from prreach_gcs.engine.hazard import GridMap, PolygonMap, SumMap
from prreach_gcs.engine.zonotope import zonotope_polygon


def test_grid_integral_of_a_cell_and_of_the_whole_map():
    values = np.array([[1.0, 2.0], [3.0, 4.0]])  # rows from low y
    grid = GridMap((0, 2, 0, 2), values)
    assert grid.integrate_polygon(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])) == pytest.approx(
        1.0
    )
    assert grid.integrate_polygon(np.array([[1, 1], [2, 1], [2, 2], [1, 2.0]])) == pytest.approx(
        4.0
    )
    big = np.array([[-5, -5], [5, -5], [5, 5], [-5, 5.0]])
    assert grid.integrate_polygon(big) == pytest.approx(values.sum())
    np.testing.assert_array_equal(grid.value_at(np.array([[0.5, 1.5], [9.0, 9.0]])), [3.0, 0.0])


def test_grid_integral_against_monte_carlo():
    rng = np.random.default_rng(0)
    grid = GridMap((1, 5, 1, 6), rng.uniform(size=(6, 5)))
    triangle = np.array([[0.5, 0.7], [4.2, 2.0], [2.5, 6.5]])
    samples = rng.uniform([0.5, 0.7], [4.2, 6.5], size=(400_000, 2))
    inside = shapely.contains_xy(shapely.Polygon(triangle), samples[:, 0], samples[:, 1])
    box_area = (4.2 - 0.5) * (6.5 - 0.7)
    values = np.where(inside, grid.value_at(samples), 0) * box_area
    assert abs(grid.integrate_polygon(triangle) - values.mean()) < 5 * values.std() / np.sqrt(
        len(values)
    )


def test_green_theorem_batch_matches_clipping():
    rng = np.random.default_rng(5)
    grid = GridMap((1, 5, 1, 6), rng.uniform(size=(6, 5)))
    polygons = np.stack(
        [zonotope_polygon(rng.uniform(-1, 7, 2), rng.normal(size=(2, 4)) * 1.5) for _ in range(40)]
        + [zonotope_polygon(np.array([20.0, 20.0]), rng.normal(size=(2, 4)))]
    )
    fast = grid.integrate_polygons(polygons)
    clipped = [grid.integrate_polygon(p) for p in polygons]
    np.testing.assert_allclose(fast, clipped, rtol=1e-10, atol=1e-12)
    assert np.all(fast[:-1] > 0) and fast[-1] == 0  # the last one is off the map


def test_polygon_map_overlaps_add_and_sum_map():
    a = shapely.box(0, 0, 2, 2)
    b = shapely.box(1, 1, 3, 3)
    polygons = PolygonMap([a, b], [1.0, 10.0])
    square = np.array([[1, 1], [2, 1], [2, 2], [1, 2.0]])
    assert polygons.integrate_polygon(square) == pytest.approx(11.0)
    assert polygons.value_at(np.array([[1.5, 1.5]]))[0] == pytest.approx(11.0)
    both = SumMap([polygons, GridMap((0, 2, 0, 2), np.ones((1, 1)))])
    assert both.integrate_polygon(square) == pytest.approx(12.0)
    assert both.content_hash() != polygons.content_hash()


def test_invalid_geometry_is_rejected_with_the_feature_named():
    bowtie = shapely.Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(GeometryError, match="feature 1 has invalid geometry"):
        PolygonMap([shapely.box(0, 0, 1, 1), bowtie], [1.0, 2.0])


@pytest.mark.parametrize(
    ("extent", "values", "error", "message"),
    [
        ((0, 1, 0, 1), np.array([[np.nan]]), NonFiniteError, "NaN"),
        ((1, 0, 0, 1), np.ones((1, 1)), GeometryError, "xmax > xmin"),
        ((0, 1, 0), np.ones((1, 1)), DimensionError, "grid extent"),
        ((0, 1, 0, 1), np.ones(3), DimensionError, "grid values"),
    ],
)
def test_bad_grids(extent, values, error, message):
    with pytest.raises(error, match=message):
        GridMap(extent, values)


def test_content_hash_tracks_values():
    a = GridMap((0, 1, 0, 1), np.ones((2, 2)))
    b = GridMap((0, 1, 0, 1), np.ones((2, 2)) * 2)
    assert a.content_hash() != b.content_hash()
    assert a.content_hash() == GridMap((0, 1, 0, 1), np.ones((2, 2))).content_hash()


def test_off_map_area_is_scored_with_the_stated_density():
    from prreach_gcs.engine.hazard import OffMapDensity

    grid = GridMap((0, 2, 0, 2), np.array([[0.1, 0.3], [0.2, 0.4]]))
    extended = OffMapDensity(grid)
    assert extended.outside_value == pytest.approx(0.4)  # the map's largest value
    half_out = np.array([[[1.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 1.0]]])  # CCW, 1 m2 outside
    inside = grid.integrate_polygons(half_out)[0]
    assert extended.integrate_polygons(half_out)[0] == pytest.approx(inside + 0.4 * 1.0)
    assert extended.integrate_polygon(half_out[0]) == pytest.approx(inside + 0.4)
    assert np.allclose(extended.value_at(np.array([[0.5, 0.5], [5.0, 5.0]])), [0.1, 0.4])


def test_off_map_gradient_matches_finite_differences_across_the_edge():
    from prreach_gcs.engine.hazard import OffMapDensity

    extended = OffMapDensity(GridMap((0, 2, 0, 2), np.array([[0.1, 0.3], [0.2, 0.4]])), 0.9)
    square = np.array([[[1.3, 0.2], [2.7, 0.4], [2.6, 1.7], [1.2, 1.5]]])  # CCW, half off
    gradient = extended.polygon_integral_gradient
    assert gradient is not None
    analytic = gradient(square)
    numeric = np.zeros_like(square)
    h = 1e-6
    for index in np.ndindex(square.shape):
        step = np.zeros_like(square)
        step[index] = h
        up, down = (
            extended.integrate_polygons(square + step),
            extended.integrate_polygons(square - step),
        )
        numeric[index] = (up[0] - down[0]) / (2 * h)
    assert np.allclose(analytic, numeric, atol=1e-5)
    inside = np.array([[[0.3, 0.2], [1.7, 0.4], [1.6, 1.7], [0.2, 1.5]]])
    assert extended.integrate_polygons(inside)[0] == extended.inner.integrate_polygons(inside)[0]
    assert np.array_equal(gradient(inside), extended.inner.polygon_integral_gradient(inside))
    polygons_only = OffMapDensity(PolygonMap([shapely.box(0, 0, 1, 1)], [1.0]))
    assert polygons_only.polygon_integral_gradient is None  # no exact gradient to give

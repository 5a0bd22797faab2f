"""Merging parallel zonotope generators: the same footprint, fewer vertices."""

from __future__ import annotations

import numpy as np
import pytest

from prreach_gcs.engine.coalesce import COALESCE_RTOL, coalesce_steps, zonotope_areas
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.engine.risk import polygon_batch

RNG = np.random.default_rng(7)
GRID = GridMap((-50.0, 50.0, -40.0, 60.0), RNG.uniform(0.0, 1.0, (9, 11)))


def _integral(centers: np.ndarray, generators: np.ndarray) -> np.ndarray:
    return GRID.integrate_polygons(polygon_batch(centers, generators).vertices)


def test_parallel_generators_merge_into_the_same_polygon():
    # Axis-aligned blocks as the wind cause's, with rounding-sized cross terms, zero columns
    # and a generator pointing the other way along x.
    x = np.array([[3.0, 0.0, 1e-4, -2.0, 0.0, 1e-21, 0.5], [0.0, 2.5, 0.0, 0.0, 0.0, 1e-3, 1e-19]])
    steps = np.stack([x, 0.5 * x])
    merged, loss, _ = coalesce_steps(steps)
    assert merged.shape == (2, 2, 2)  # two directions left: x and y
    assert 0.0 <= loss <= COALESCE_RTOL
    np.testing.assert_allclose(zonotope_areas(merged), zonotope_areas(steps), rtol=1e-13)
    centers = np.array([[1.3, 2.1], [-7.7, 12.9]])
    np.testing.assert_allclose(_integral(centers, merged), _integral(centers, steps), rtol=1e-12)


def test_the_gap_bounds_how_far_the_merged_footprint_is_from_the_original():
    # Parallel to within 1e-10: merged when allowed, and the support functions (the Hausdorff
    # distance of two convex sets is their largest difference) differ by at most the gap.
    x = np.array([[3.0, 2.0, 0.0, 1.5], [3e-10, -1e-10, 2.0, 0.0]])
    merged, _, (gap,) = coalesce_steps(x[None], rtol=1.0)  # ~1e-10 of the area lost
    assert merged.shape[-1] == 2 and 0.0 < gap < 1e-9
    angles = np.linspace(0.0, 2 * np.pi, 100_001)
    u = np.stack([np.cos(angles), np.sin(angles)])
    difference = np.abs(u.T @ x).sum(axis=1) - np.abs(u.T @ merged[0]).sum(axis=1)
    assert difference.min() >= -1e-14 and difference.max() <= gap + 1e-14  # rounding of ~7
    assert difference.max() >= 0.25 * gap  # not loose by orders of magnitude (2e-10, 4e-10)


def test_directions_just_below_pi_merge_with_those_just_above_zero():
    # (1, -1e-18) turns into (-1, 1e-18), angle ~pi, parallel to (2, 0) at angle 0.
    step = np.array([[[2.0, 1.0, 0.0], [0.0, -1e-18, 1.0]]])
    merged, _, _ = coalesce_steps(step)
    assert merged.shape[-1] == 2
    np.testing.assert_allclose(np.abs(merged[0]).sum(axis=1), [3.0, 1.0], rtol=1e-15)


def test_generators_in_general_position_are_kept():
    step = RNG.normal(size=(3, 2, 5))
    merged, loss, gaps = coalesce_steps(step)
    assert merged.shape == step.shape and loss == 0.0 and not gaps.any()
    centers = RNG.uniform(-20, 20, (3, 2))
    np.testing.assert_allclose(_integral(centers, merged), _integral(centers, step), rtol=1e-12)


def test_a_merge_that_would_lose_area_is_not_made():
    # Directions 1e-10 apart are merge candidates, but merging them loses ~1e-10 of the area.
    step = np.array([[[1.0, 1.0, 0.0], [0.0, 1e-10, 1.0]]])
    merged, loss, gaps = coalesce_steps(step)
    assert merged.shape[-1] == 3 and loss == 0.0 and not gaps.any()
    np.testing.assert_array_equal(merged, step)


@pytest.mark.parametrize("g", [1, 2, 6])
def test_zonotope_area_is_the_polygons(g):
    generators = RNG.normal(size=(4, 2, g))
    shoelace = polygon_batch(np.zeros((4, 2)), generators).areas
    np.testing.assert_allclose(zonotope_areas(generators), shoelace, rtol=1e-12, atol=1e-12)

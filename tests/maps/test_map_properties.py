"""Property-based: maps accept only probabilities, and a footprint's mean density never drops
below zero or above the map's largest value, wherever it lies (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from prreach_gcs.engine.hazard import GridMap, OffMapDensity
from prreach_gcs.maps import MapDataError
from prreach_gcs.maps.grids import check_lambda

EXTENT = (-100.0, 100.0, -50.0, 150.0)
probabilities = arrays(float, st.tuples(st.integers(1, 6), st.integers(1, 6)),
                       elements=st.floats(0.0, 1.0))  # fmt: skip
anything = arrays(float, st.tuples(st.integers(1, 4), st.integers(1, 4)),
                  elements=st.floats(allow_nan=True, allow_infinity=True))  # fmt: skip


def box(cx: float, cy: float, hx: float, hy: float) -> np.ndarray:
    """Counter-clockwise vertices, as the engine's footprints are."""
    return np.array(
        [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]]
    )


@settings(max_examples=200, deadline=None)
@given(anything)
def test_values_are_accepted_exactly_when_every_one_is_a_probability(values):
    valid = bool(np.all((values >= 0) & (values <= 1)))  # False for NaN
    if valid:
        assert check_lambda("grid", values) is values
    else:
        with pytest.raises(MapDataError, match="at most 1"):
            check_lambda("grid", values)


@settings(max_examples=200, deadline=None)
@given(probabilities, st.floats(-500, 500), st.floats(-500, 500), st.floats(0.5, 400),
       st.floats(0.5, 400))  # fmt: skip
def test_mean_density_of_any_footprint_stays_within_the_maps_values(values, cx, cy, hx, hy):
    grid = OffMapDensity(GridMap(EXTENT, values))
    vertices = box(cx, cy, hx, hy)
    area = 4 * hx * hy
    (batch,) = grid.integrate_polygons(vertices[None])
    exact = grid.integrate_polygon(vertices)
    assert batch == pytest.approx(exact, rel=1e-7, abs=1e-9 * area)
    assert -1e-9 * area <= batch <= values.max() * area * (1 + 1e-9) + 1e-9 * area


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(-90, 90), st.floats(-40, 140),
       st.lists(st.floats(0.5, 2000), min_size=2, max_size=6))  # fmt: skip
def test_on_a_uniform_map_growing_boxes_never_lower_the_mean_density(value, cx, cy, halves):
    grid = OffMapDensity(GridMap(EXTENT, np.full((3, 3), value)))
    means = [grid.integrate_polygons(box(cx, cy, h, h)[None])[0] / (4 * h * h)
             for h in sorted(halves)]  # fmt: skip
    assert np.allclose(means, value, rtol=1e-9, atol=1e-12)

"""Exact aggregation: population conserved, coverage equals the union's area, overlaps."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest
import shapely

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.maps import aggregate_to_grid, coverage_fraction, grid_shape, read_geojson
from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.grids import cell_boxes


def _cell_area(extent, shape):
    return shapely.area(cell_boxes(extent, shape))


def test_two_overlapping_squares_by_hand():
    squares = [shapely.box(0, 0, 2, 2), shapely.box(1, 1, 3, 3)]
    grid = aggregate_to_grid(squares, [1.0, 10.0], (0.0, 4.0, 0.0, 4.0), (2, 2))
    # values[iy, ix] over 2 x 2 cells: cell (0, 0) holds 4 m^2 of the first square and 1 of
    # the second, (0, 1) and (1, 0) 1 m^2 of the second, (1, 1) 1 m^2 of the second.
    assert grid == pytest.approx(np.array([[(4 + 10) / 4, 10 / 4], [10 / 4, 10 / 4]]))


def test_rows_run_from_low_y():
    grid = aggregate_to_grid([shapely.box(0, 3, 1, 4)], [1.0], (0.0, 2.0, 0.0, 4.0), (2, 2))
    assert grid[1, 0] == pytest.approx(0.5) and grid[0].sum() == 0.0


def test_whole_city_population_conserved(data, data_dir):
    groups = read_geojson(data_dir / phl.BLOCK_GROUPS_FILE, id_field="GEOID")
    frame = LocalFrame(40.0, -75.13)
    projected = groups.project(frame)
    density = phl.population_density(groups)
    areas = shapely.area(projected.geometries)
    xmin, ymin, xmax, ymax = shapely.total_bounds(projected.geometries)
    extent = (xmin - 1.0, xmax + 1.0, ymin - 1.0, ymax + 1.0)
    shape = grid_shape(extent, 250.0)
    grid = aggregate_to_grid(projected.geometries, density, extent, shape)
    total = float((grid * _cell_area(extent, shape).reshape(shape)).sum())
    # Exact: the grid holds what the polygon map holds, to rounding.
    assert total == pytest.approx(float(np.dot(density, areas)), rel=1e-9)
    # Against the census total: density = total_pop / ALAND is spread over the whole outline,
    # water included, so the map holds more people than the census counted (1.0 % for the
    # city, 4.1 % for the fixture's riverside groups); that surplus is exactly density x water
    # area (the projected outline area equals ALAND + AWATER).
    surplus = float(np.dot(density, areas - groups.column("ALAND")))
    assert total - surplus == pytest.approx(data.total_pop, rel=2e-4)
    assert total == pytest.approx(data.total_pop, rel=data.water_surplus)


def test_window_grid_and_polygon_maps_hold_the_same_integral(data_dir, frame, window):
    exact = phl.person_map(data_dir / phl.BLOCK_GROUPS_FILE, frame, window)
    grid = phl.person_map(data_dir / phl.BLOCK_GROUPS_FILE, frame, window, cell_m=25.0)
    xmin, xmax, ymin, ymax = window
    whole = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    assert grid.integrate_polygon(whole) == pytest.approx(exact.integrate_polygon(whole), rel=1e-9)


def test_coverage_fraction_equals_union_area(osm_parts, building_window):
    shape = grid_shape(building_window, 50.0)
    coverage = coverage_fraction(osm_parts, building_window, shape)
    covered = float((coverage * _cell_area(building_window, shape).reshape(shape)).sum())
    assert covered == pytest.approx(shapely.union_all(osm_parts).area, rel=1e-9)
    assert coverage.min() >= 0.0 and coverage.max() <= 1.0 + 1e-12


def test_coverage_counts_overlaps_once():
    squares = [shapely.box(0, 0, 2, 2), shapely.box(1, 1, 3, 3), shapely.box(0, 0, 2, 2)]
    coverage = coverage_fraction(squares, (0.0, 4.0, 0.0, 4.0), (1, 1))
    assert coverage[0, 0] == pytest.approx(7.0 / 16.0)


def test_aggregation_is_quick(data_dir, frame, window):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        phl.building_map(data_dir / phl.OSM_BUILDINGS_FILE, frame, window, cell_m=10.0)
    # 8,000 footprints (full data) onto 34,000 cells: vectorised GEOS calls take about two seconds.
    assert time.perf_counter() - start < 15.0

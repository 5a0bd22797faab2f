"""Loaders on the real files (the fixture, and the full data where present): block groups, OSM
and LI footprints, the paper's grids."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from prreach_gcs.maps import load_map, read_geojson
from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.registry import PAPER_EXTENT


def test_block_groups_read_with_geoid_labels(data, data_dir):
    groups = read_geojson(data_dir / phl.BLOCK_GROUPS_FILE, id_field="GEOID")
    assert len(groups) == data.block_groups
    assert groups.repaired == () and groups.dropped == ()
    assert groups.labels[0].startswith("feature 0 (GEOID 42101")
    assert groups.column("total_pop").sum() == data.total_pop


def test_block_group_density_in_readme_range(data, data_dir):
    density_km2 = phl.population_density(read_geojson(data_dir / phl.BLOCK_GROUPS_FILE)) * 1e6
    low, high = data.median_density_km2
    assert low < np.median(density_km2) < high
    low, high = data.max_density_km2
    assert low < density_km2.max() < high
    assert np.count_nonzero(density_km2 == 0) == data.zero_pop_groups


def test_osm_buildings_repaired_and_degenerate_dropped(data, data_dir):
    with pytest.warns(
        UserWarning,
        match=rf"repaired 1 invalid .*{data.osm_repaired}\b.*dropped 1 .*{data.osm_dropped}\b",
    ):
        buildings = read_geojson(data_dir / phl.OSM_BUILDINGS_FILE)
    assert buildings.repaired == (data.osm_repaired,)
    assert buildings.dropped == (data.osm_dropped,)
    assert len(buildings) == data.osm_buildings
    assert shapely.is_valid(buildings.geometries).all()
    assert np.count_nonzero(buildings.flag("is_parking")) == data.osm_parking


def test_li_buildings_four_repairs(data, data_dir):
    with pytest.warns(UserWarning, match="repaired 4 invalid"):
        li = read_geojson(data_dir / phl.LI_BUILDINGS_FILE)
    assert len(li) == data.li_buildings and len(li.repaired) == 4


def test_osm_coverage_matches_readme(data, osm_parts, building_window):
    xmin, xmax, ymin, ymax = building_window
    coverage = shapely.union_all(osm_parts).area / ((xmax - xmin) * (ymax - ymin))
    assert coverage == pytest.approx(data.building_coverage, abs=0.01)


def test_window_lies_inside_the_lonlat_box(frame, window):
    xmin, xmax, ymin, ymax = window
    corners = frame.to_wgs84(np.array([xmin, xmin, xmax, xmax]), np.array([ymin, ymax, ymin, ymax]))
    lon0, lat0, lon1, lat1 = phl.CENTER_CITY_EAST_LONLAT
    assert np.all((corners[:, 0] >= lat0) & (corners[:, 0] <= lat1))
    assert np.all((corners[:, 1] >= lon0) & (corners[:, 1] <= lon1))
    assert 1600 < xmax - xmin < 1700 and 2000 < ymax - ymin < 2100  # README: ~2.05 x 1.67 km


def test_projection_is_north_east(data_dir, frame):
    groups = read_geojson(data_dir / phl.BLOCK_GROUPS_FILE).project(frame)
    # The city's northernmost block groups must have the largest x (north) in the frame.
    lonlat = read_geojson(data_dir / phl.BLOCK_GROUPS_FILE).geometries
    north_lat = np.argmax([g.bounds[3] for g in lonlat])
    east_lon = np.argmax([g.bounds[2] for g in lonlat])
    assert np.argmax(shapely.bounds(groups.geometries)[:, 2]) == north_lat
    assert np.argmax(shapely.bounds(groups.geometries)[:, 3]) == east_lon


def test_paper_grids_origin_lower(data_dir):
    # From the data directory's CSVs (the embedded copy is compared in test_maps_registry).
    paper = load_map("paper", data_dir=data_dir)
    rows = np.loadtxt(data_dir / "prreach-paper" / "pop_density.csv", delimiter=",")
    person = paper.maps["person"]
    assert person.values.shape == (6, 5) and person.bounds == PAPER_EXTENT
    # First CSV row is the lowest y (origin='lower'); cells are 0.8 wide in x, 5/6 tall in y.
    low_left = person.value_at(np.array([[1.4, 1.0 + 5 / 12]]))[0]
    top_right = person.value_at(np.array([[4.6, 6.0 - 5 / 12]]))[0]
    assert low_left == rows[0, 0] and top_right == rows[5, 4]
    assert paper.maps["building"].values.max() == pytest.approx(8.22639025995393e-4)
    assert paper.frame is None and paper.units == "map units"

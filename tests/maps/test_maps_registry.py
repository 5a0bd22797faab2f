"""Named maps, the embedded default map, the OSM/LI cross-check and the Philadelphia CONOPS."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
import shapely

from prreach_gcs.maps import load_map
from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.grids import cell_boxes
from prreach_gcs.maps.registry import DATA_ENV
from prreach_gcs.scenarios import PHILADELPHIA_CONOPS


def test_default_map_loads_without_the_data_dir(tmp_path):
    # A fresh process, with the data directory pointed at nothing and run from elsewhere.
    code = (
        "from prreach_gcs.maps import load_map; m = load_map('default');"
        "print(m.frame.lat_deg, sorted(m.maps), m.maps['person'].values.shape)"
    )
    env = {"PRREACH_DATA_DIR": str(tmp_path / "absent"), "PATH": "/usr/bin:/bin"}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[:3] == ["39.9469", "['building',", "'person']"]


def test_paper_map_is_embedded_and_used_without_a_data_dir(tmp_path):
    # A fresh process with no data directory, run from elsewhere: the package's own copy.
    code = (
        "from prreach_gcs.maps import load_map; m = load_map('paper');"
        "print(m.units.replace(' ', '_'), m.frame, m.maps['person'].values.shape)"
    )
    env = {"PATH": "/usr/bin:/bin"}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["map_units", "None", "(6,", "5)"]


def test_embedded_paper_map_holds_the_csv_values(data_dir, monkeypatch):
    monkeypatch.delenv(DATA_ENV, raising=False)
    embedded, from_csv = load_map("paper"), load_map("paper", data_dir=data_dir)
    assert embedded.extent == from_csv.extent and embedded.units == from_csv.units
    for outcome in ("person", "building"):
        assert np.array_equal(embedded.maps[outcome].values, from_csv.maps[outcome].values)


def test_data_dir_overrides_the_embedded_paper_map(tmp_path, monkeypatch):
    monkeypatch.setenv(DATA_ENV, str(tmp_path))
    with pytest.raises(MapDataError, match=r"pop_density.csv: no such file"):
        load_map("paper")


def test_philadelphia_without_a_data_dir_points_at_the_fix(monkeypatch):
    monkeypatch.delenv(DATA_ENV, raising=False)
    with pytest.raises(MapDataError, match=rf"no data directory; set \${DATA_ENV}"):
        load_map("philadelphia")


def test_default_map_matches_a_fresh_build(data_dir, building_window):
    # Guards against a stale committed default map: rebuild it from the data and compare.
    # The fixture holds every block group of the window, but buildings only in its box:
    # the building grid is compared on the cells inside that box.
    default = load_map("default")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fresh = load_map("philadelphia", data_dir=data_dir, cell_m=default.meta["cell_m"])
    assert default.extent == pytest.approx(fresh.extent)
    assert default.maps["person"].values == pytest.approx(
        fresh.maps["person"].values, rel=1e-6, abs=1e-7
    )
    cells = cell_boxes(default.extent, default.maps["building"].values.shape)
    inside = shapely.within(cells, shapely.box(*np.take(building_window, [0, 2, 1, 3])))
    assert inside.sum() > 100
    assert default.maps["building"].values[inside] == pytest.approx(
        fresh.maps["building"].values[inside], rel=1e-6, abs=1e-7
    )


def test_philadelphia_maps_are_probabilities(data_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        city = load_map("philadelphia", data_dir=data_dir)
    assert city.units == "m" and city.frame is not None
    person, building = city.maps["person"], city.maps["building"]
    assert person.values.min() >= 0.0 and person.values.max() < 0.25
    assert set(np.unique(building.values)) == {1.0}


def test_osm_against_city_footprints(data_dir, frame):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check = phl.building_cross_check(
            data_dir / phl.OSM_BUILDINGS_FILE, data_dir / phl.LI_BUILDINGS_FILE, frame
        )
    # Measured 0.71 with parking excluded (the README quotes 0.77, computed some other way).
    assert 0.68 < check.overlap_over_union < 0.75
    assert check.li_coverage == pytest.approx(check.osm_coverage, abs=0.03)


@pytest.mark.parametrize("conops", PHILADELPHIA_CONOPS, ids=lambda c: c.name)
def test_philadelphia_conops_fly_across_the_map(conops, frame, window):
    local = conops.local(frame)
    xmin, xmax, ymin, ymax = window
    half = local.initial_half_width
    for x, y in (local.start_xy, local.target_xy):
        assert xmin + half < x < xmax - half and ymin + half < y < ymax - half
    assert 300.0 < local.distance < 900.0 and local.units == "m"

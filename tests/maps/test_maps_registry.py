"""Named maps, the embedded default map, the OSM/LI cross-check and the Philadelphia CONOPS."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from prreach_gcs.maps import load_map
from prreach_gcs.maps import philadelphia as phl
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


def test_default_map_matches_a_fresh_build(data_dir):
    # Guards against a stale committed default map: rebuild it from the data and compare.
    default = load_map("default")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fresh = load_map("philadelphia", data_dir=data_dir, cell_m=default.meta["cell_m"])
    assert default.extent == pytest.approx(fresh.extent)
    for outcome in ("person", "building"):
        assert default.maps[outcome].values == pytest.approx(
            fresh.maps[outcome].values, rel=1e-6, abs=1e-7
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

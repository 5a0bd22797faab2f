"""Malformed files and invalid geometry: precise messages that name the file and feature."""

from __future__ import annotations

import json

import numpy as np
import pytest

from prreach_gcs.maps import (
    MapDataError,
    load_bundle,
    load_grid_csv,
    load_grid_npy,
    load_map,
    read_geojson,
)

EXTENT = (0.0, 1.0, 0.0, 1.0)
SQUARE = [[[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]]]
BOWTIE = [[[0, 0], [2, 2], [2, 0], [0, 2], [0, 0]]]


def _collection(tmp_path, features, name="bad.geojson"):
    path = tmp_path / name
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def _feature(coordinates, kind="Polygon", ident=None, **properties):
    feature = {"type": "Feature", "geometry": {"type": kind, "coordinates": coordinates}}
    feature["properties"] = properties
    if ident is not None:
        feature["id"] = ident
    return feature


def test_not_json(tmp_path):
    path = tmp_path / "broken.geojson"
    path.write_text('{"type": "FeatureCollection", "features": [')
    with pytest.raises(MapDataError, match=r"broken\.geojson: not valid GeoJSON text"):
        read_geojson(path)


def test_missing_file(tmp_path):
    with pytest.raises(MapDataError, match=r"nothing\.geojson: cannot read the file"):
        read_geojson(tmp_path / "nothing.geojson")


def test_not_a_feature_collection(tmp_path):
    path = tmp_path / "geometry.geojson"
    path.write_text(json.dumps({"type": "Polygon", "coordinates": SQUARE}))
    with pytest.raises(MapDataError, match=r"geometry\.geojson: field 'type' must be"):
        read_geojson(path)


def test_point_feature_named(tmp_path):
    path = _collection(tmp_path, [_feature(SQUARE), _feature([0, 0], kind="Point", ident="p1")])
    with pytest.raises(MapDataError, match=r"feature 1 \(id p1\): field 'geometry.type'.*'Point'"):
        read_geojson(path)


def test_missing_geometry_named(tmp_path):
    path = _collection(tmp_path, [{"type": "Feature", "properties": {}}])
    with pytest.raises(MapDataError, match=r"bad\.geojson: feature 0: field 'geometry'"):
        read_geojson(path)


def test_malformed_coordinates_named(tmp_path):
    path = _collection(tmp_path, [_feature([[[0, 0], [1]]], GEOID="42")])
    with pytest.raises(MapDataError, match=r"feature 0 \(GEOID 42\): field 'geometry.coordinates'"):
        read_geojson(path, id_field="GEOID")


def test_non_numeric_field_named(tmp_path):
    path = _collection(tmp_path, [_feature(SQUARE, total_pop=5), _feature(SQUARE, total_pop="n/a")])
    features = read_geojson(path)
    with pytest.raises(MapDataError, match=r"feature 1: field 'total_pop' must be a finite number"):
        features.column("total_pop")


def test_invalid_geometry_repaired(tmp_path):
    path = _collection(tmp_path, [_feature(SQUARE), _feature(BOWTIE, ident="bow")])
    with pytest.warns(UserWarning, match=r"repaired 1 invalid geometries \(feature 1 \(id bow\)\)"):
        features = read_geojson(path)
    assert features.repaired == ("feature 1 (id bow)",)
    assert features.geometries[1].is_valid and features.geometries[1].area == pytest.approx(2.0)


def test_invalid_geometry_rejected(tmp_path):
    path = _collection(tmp_path, [_feature(SQUARE), _feature(BOWTIE, ident="bow")])
    with pytest.raises(MapDataError, match=r"feature 1 \(id bow\): Self-intersection"):
        read_geojson(path, on_invalid="raise")


def test_zero_area_polygon_dropped(tmp_path):
    flat = [[[0, 0], [1, 1], [2, 2], [0, 0]]]
    path = _collection(tmp_path, [_feature(SQUARE), _feature(flat)])
    with pytest.warns(UserWarning, match=r"dropped 1 without area \(feature 1\)"):
        features = read_geojson(path)
    assert len(features) == 1 and features.dropped == ("feature 1",)


def test_csv_not_a_number(tmp_path):
    path = tmp_path / "grid.csv"
    path.write_text("0.1,0.2\n0.3,abc\n")
    with pytest.raises(MapDataError, match=r"grid\.csv: line 2, column 2: 'abc' is not a number"):
        load_grid_csv(path, EXTENT)


def test_csv_ragged(tmp_path):
    path = tmp_path / "grid.csv"
    path.write_text("0.1,0.2\n0.3\n")
    with pytest.raises(MapDataError, match=r"different numbers of columns \[1, 2\]"):
        load_grid_csv(path, EXTENT)


def test_csv_negative(tmp_path):
    path = tmp_path / "grid.csv"
    path.write_text("0.1,-0.2\n")
    with pytest.raises(MapDataError, match="finite and non-negative"):
        load_grid_csv(path, EXTENT)


def test_npy_round_trip_and_wrong_rank(tmp_path):
    good, bad = tmp_path / "good.npy", tmp_path / "bad.npy"
    np.save(good, np.arange(6.0).reshape(2, 3) / 10)
    np.save(bad, np.zeros((2, 2, 2)))
    assert load_grid_npy(good, EXTENT).value_at(np.array([[0.9, 0.9]]))[0] == 0.5
    with pytest.raises(MapDataError, match=r"bad\.npy: expected a 2-D numeric array"):
        load_grid_npy(bad, EXTENT)


def test_bundle_not_npz(tmp_path):
    path = tmp_path / "map.npz"
    path.write_text("not a zip")
    with pytest.raises(MapDataError, match=r"map\.npz: not a readable map bundle"):
        load_bundle(path)


def test_bundle_missing_field(tmp_path):
    path = tmp_path / "map.npz"
    np.savez(path, extent=np.array([0.0, 1.0, 0.0, 1.0]), map_person=np.zeros((2, 2)))
    with pytest.raises(MapDataError, match=r"map\.npz: missing field 'home'"):
        load_bundle(path)


def test_unknown_map_name():
    with pytest.raises(
        MapDataError, match=r"unknown map 'atlantis': use one of paper, philadelphia"
    ):
        load_map("atlantis")


def test_missing_data_dir_points_at_the_fix(tmp_path):
    with pytest.raises(MapDataError, match=r"no such file; set \$PRREACH_DATA_DIR"):
        load_map("paper", data_dir=tmp_path)


def _write_csv(path, values):
    path = path.with_suffix(".csv")
    path.write_text("\n".join(",".join(repr(float(v)) for v in row) for row in values) + "\n")
    return load_grid_csv(path, EXTENT)


def _write_npy(path, values):
    path = path.with_suffix(".npy")
    np.save(path, values)
    return load_grid_npy(path, EXTENT)


def _write_npz(path, values):
    path = path.with_suffix(".npz")
    np.savez(path, extent=np.array(EXTENT), home=np.array([39.95, -75.15, 0.0]),
             meta=np.array("{}"), map_person=values)  # fmt: skip
    return load_bundle(path)


@pytest.mark.parametrize("loader", [_write_csv, _write_npy, _write_npz])
@pytest.mark.parametrize("bad", [-0.2, float("nan"), float("inf"), 1e308, 1.5])
def test_every_grid_loader_refuses_values_that_are_not_probabilities(tmp_path, loader, bad):
    values = np.array([[0.1, 0.2], [0.3, bad]])
    with pytest.raises(MapDataError, match=r"finite and non-negative, at most 1.*cell \[1, 1\]"):
        loader(tmp_path / "grid", values)
    assert loader(tmp_path / "good", np.array([[0.0, 0.2], [0.3, 1.0]])) is not None


def test_bundle_with_text_values_is_refused(tmp_path):
    path = tmp_path / "map.npz"
    np.savez(path, extent=np.array(EXTENT), home=np.array([]), meta=np.array("{}"),
             map_person=np.array([["a", "b"]]))  # fmt: skip
    with pytest.raises(MapDataError, match=r"'map_person' must be a 2-D numeric array"):
        load_bundle(path)


def test_map_files_over_the_size_limit_are_refused(tmp_path, monkeypatch):
    import prreach_gcs.maps.bundle as bundle
    import prreach_gcs.maps.grids as grids

    with pytest.raises(MapDataError, match=r"/dev/zero: .*over the size limit of 256 MiB"):
        load_grid_csv("/dev/zero", EXTENT)
    with pytest.raises(MapDataError, match=r"/dev/zero: .*not a regular file"):
        load_grid_npy("/dev/zero", EXTENT)
    with pytest.raises(MapDataError, match=r"/dev/zero: .*over the size limit"):
        read_geojson("/dev/zero")
    # A bundle that is small on disk but unpacks past the limit (a zip bomb).
    monkeypatch.setattr(bundle, "MAX_MAP_FILE_BYTES", 2**20)
    monkeypatch.setattr(grids, "MAX_MAP_FILE_BYTES", 2**20)
    bomb = tmp_path / "bomb.npz"
    np.savez_compressed(bomb, extent=np.array(EXTENT), home=np.array([]), meta=np.array("{}"),
                        map_person=np.zeros((512, 512)))  # fmt: skip
    assert bomb.stat().st_size < 2**20
    with pytest.raises(MapDataError, match=r"bomb\.npz: .*unpacks to over the size limit of 1 MiB"):
        load_bundle(bomb)
    big = tmp_path / "big.npy"
    np.save(big, np.zeros((512, 512)))
    with pytest.raises(MapDataError, match=r"big\.npy: .*over the size limit of 1 MiB"):
        load_grid_npy(big, EXTENT)

"""Hazard maps from files and real data: loaders, lambda models, fit cache, named maps.

Adapters only: file formats, projection to the local frame, aggregation to grids and the
documented lambda models.  The numerics (maps, integrals, surrogates) live in
:mod:`prreach_gcs.engine`.
"""

from prreach_gcs.maps.bundle import MapBundle, load_bundle, save_bundle
from prreach_gcs.maps.cache import default_cache_dir, fit_cached, fit_key
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.geojson import FeatureSet, read_geojson
from prreach_gcs.maps.grids import (
    aggregate_to_grid,
    coverage_fraction,
    grid_shape,
    load_grid_csv,
    load_grid_npy,
)
from prreach_gcs.maps.lambdas import SORA_CRITICAL_AREA_1M_M2, building_lambda, person_lambda
from prreach_gcs.maps.registry import MAP_NAMES, NamedMap, data_root, load_map

__all__ = [
    "MAP_NAMES",
    "SORA_CRITICAL_AREA_1M_M2",
    "FeatureSet",
    "MapBundle",
    "MapDataError",
    "NamedMap",
    "aggregate_to_grid",
    "building_lambda",
    "coverage_fraction",
    "data_root",
    "default_cache_dir",
    "fit_cached",
    "fit_key",
    "grid_shape",
    "load_bundle",
    "load_grid_csv",
    "load_grid_npy",
    "load_map",
    "person_lambda",
    "read_geojson",
    "save_bundle",
]

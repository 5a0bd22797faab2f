"""Shared fixtures of the map tests: the frame, the Center City East window, and each data
set's OSM footprints built once (``data`` and ``data_dir`` come from ``tests/conftest.py``)."""

from __future__ import annotations

import warnings

import pytest

from prreach_gcs.maps import philadelphia as phl


@pytest.fixture(scope="session")
def frame():
    return phl.philadelphia_frame()


@pytest.fixture(scope="session")
def window(frame):
    return phl.window_extent(frame, phl.CENTER_CITY_EAST_LONLAT)


@pytest.fixture(scope="session")
def building_window(data, frame):
    """The part of the window the data set's OSM layer is complete in."""
    return phl.window_extent(frame, data.building_box)


@pytest.fixture(scope="session")
def osm_parts(data_dir, frame, building_window):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the repairs are asserted in test_maps_loaders
        return phl.building_footprints(data_dir / phl.OSM_BUILDINGS_FILE, frame, building_window)

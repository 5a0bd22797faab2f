"""The local NED frame against pyproj's geodesic on the WGS84 ellipsoid, to the millimetre."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import Geod

from prreach_gcs.geodesy import LocalFrame

HOME = (39.9469, -75.1524, 12.0)  # Washington Square, Philadelphia
GEOD = Geod(ellps="WGS84")


@pytest.fixture(scope="module")
def frame() -> LocalFrame:
    return LocalFrame(*HOME)


def test_wgs84_to_ned_and_back_is_exact_to_a_millimetre(frame):
    rng = np.random.default_rng(7)
    north, east = rng.uniform(-3000.0, 3000.0, (2, 200))
    down = rng.uniform(-120.0, 5.0, 200)
    lat, lon, alt = frame.to_wgs84(north, east, down).T
    back = frame.to_ned(lat, lon, alt)
    assert np.max(np.abs(back - np.column_stack([north, east, down]))) < 1e-3


def test_distance_and_bearing_from_home_are_geodesic(frame):
    # The azimuthal-equidistant frame keeps distance and bearing from its origin exact.
    for bearing_deg, distance_m in ((0.0, 1500.0), (90.0, 800.0), (225.0, 2500.0)):
        lon, lat, _ = GEOD.fwd(HOME[1], HOME[0], bearing_deg, distance_m)
        north, east, _ = frame.to_ned(lat, lon)
        assert np.hypot(north, east) == pytest.approx(distance_m, abs=1e-3)
        assert np.degrees(np.arctan2(east, north)) % 360.0 == pytest.approx(bearing_deg, abs=1e-6)


def test_down_is_home_altitude_minus_altitude(frame):
    assert frame.to_ned(HOME[0], HOME[1], 72.0) == pytest.approx([0.0, 0.0, 12.0 - 72.0])
    assert frame.to_ned(HOME[0], HOME[1]) == pytest.approx([0.0, 0.0, 0.0])


def test_an_invalid_home_is_refused():
    with pytest.raises(ValueError, match="not a valid WGS84 position"):
        LocalFrame(95.0, 0.0)

"""WGS84 <-> local north-east-down frame at a home position (pyproj).

The local frame is an azimuthal equidistant projection centred at home, which keeps distances
and bearings from home exact and is within millimetres of a tangent plane over the few
kilometres a CONOPS spans.  ``north`` is the engine's ``x`` and ``east`` its ``y``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from pyproj import Transformer

__all__ = ["LocalFrame"]


@dataclass(frozen=True)
class LocalFrame:
    """A local NED frame with its origin at ``(lat_deg, lon_deg, alt_m)``."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    _forward: Transformer = field(init=False, repr=False, compare=False)
    _inverse: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"home ({self.lat_deg}, {self.lon_deg}) is not a valid WGS84 position")
        local = f"+proj=aeqd +lat_0={self.lat_deg} +lon_0={self.lon_deg} +datum=WGS84 +units=m"
        object.__setattr__(
            self, "_forward", Transformer.from_crs("EPSG:4326", local, always_xy=True)
        )
        object.__setattr__(
            self, "_inverse", Transformer.from_crs(local, "EPSG:4326", always_xy=True)
        )

    def to_ned(
        self, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike | None = None
    ) -> np.ndarray:
        """``(..., 3)`` north, east, down in metres (down = home altitude - altitude)."""
        east, north = self._forward.transform(
            np.asarray(lon_deg, float), np.asarray(lat_deg, float)
        )
        alt = self.alt_m if alt_m is None else np.asarray(alt_m, float)
        down = self.alt_m - np.asarray(alt, float)
        return np.stack(np.broadcast_arrays(north, east, down), axis=-1)

    def to_wgs84(
        self, north_m: ArrayLike, east_m: ArrayLike, down_m: ArrayLike = 0.0
    ) -> np.ndarray:
        """``(..., 3)`` latitude, longitude (degrees) and altitude (m) of NED points."""
        lon, lat = self._inverse.transform(np.asarray(east_m, float), np.asarray(north_m, float))
        alt = self.alt_m - np.asarray(down_m, float)
        return np.stack(np.broadcast_arrays(lat, lon, alt), axis=-1)

"""CONOPS definitions for the paper's map and for Center City East, Philadelphia.

The paper's CONOPS (Section V-C): hold altitude and fly to the origin from an initial set, a
2 x 2 square centred at (5.5, 6) in map units, over a map spanning x in [1, 5], y in [1, 6].
The Philadelphia CONOPS do the same on real data in metres: each flies a few hundred metres
across the Center City East map from an initial square to a target, both given in lat/lon so
that they stay put whatever frame a caller uses.  The frame's home (origin) is
:data:`~prreach_gcs.maps.philadelphia.PHILADELPHIA_HOME`, Washington Square, which is also
the target of every CONOPS, as the origin is the paper's target.  The first one is the
reproduction's: it starts in the densest blocks of the window, and even its sensor-error flight
(which first drifts away from the target) stays inside the data window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.maps.philadelphia import PHILADELPHIA_HOME

__all__ = ["PAPER_CONOPS", "PHILADELPHIA_CONOPS", "ConopsSpec", "GeoConops", "philadelphia_conops"]


@dataclass(frozen=True)
class ConopsSpec:
    """A CONOPS in local coordinates (engine x, y): initial square, target, altitude.

    ``units`` is ``"m"`` for real maps (x = north, y = east) or ``"map units"`` (the paper).
    """

    name: str
    start_xy: tuple[float, float]
    initial_half_width: float
    target_xy: tuple[float, float]
    altitude: float
    units: str
    description: str = ""

    @property
    def distance(self) -> float:
        return float(np.hypot(*np.subtract(self.target_xy, self.start_xy)))


@dataclass(frozen=True)
class GeoConops:
    """A CONOPS with its start and target in WGS84; :meth:`local` puts it in a frame."""

    name: str
    start_lat_lon: tuple[float, float]
    target_lat_lon: tuple[float, float]
    initial_half_width_m: float
    altitude_m: float
    description: str

    def local(self, frame: LocalFrame) -> ConopsSpec:
        start = frame.to_ned(*self.start_lat_lon)[:2]
        target = frame.to_ned(*self.target_lat_lon)[:2]
        return ConopsSpec(
            name=self.name,
            start_xy=(float(start[0]), float(start[1])),
            initial_half_width=self.initial_half_width_m,
            target_xy=(float(target[0]), float(target[1])),
            altitude=self.altitude_m,
            units="m",
            description=self.description,
        )


PAPER_CONOPS = ConopsSpec(
    name="paper",
    start_xy=(5.5, 6.0),
    initial_half_width=1.0,
    target_xy=(0.0, 0.0),
    altitude=0.0,
    units="map units",
    description="PRReach Section V-C: from a 2 x 2 square centred at (5.5, 6) to the origin",
)

# Initial squares of 50 m: a GNSS-grade position set widened to a city block's scale so that
# reach sets cross blocks (Center City blocks are 120-150 m).  60 m altitude: clear of the
# rowhouses, below the towers, as a delivery or inspection flight would fly.  Every one flies
# to the frame's home, Washington Square; they differ in name, start and description only.
CITY_HALF_WIDTH_M = 25.0
CITY_ALTITUDE_M = 60.0
PHILADELPHIA_CONOPS: tuple[GeoConops, ...] = tuple(
    GeoConops(
        name=name,
        start_lat_lon=start,
        target_lat_lon=PHILADELPHIA_HOME[:2],
        initial_half_width_m=CITY_HALF_WIDTH_M,
        altitude_m=CITY_ALTITUDE_M,
        description=description,
    )
    for name, start, description in (
        (
            "midtown-to-washington-square",
            (39.9490, -75.1600),
            "Midtown Village (near 12th & Sansom) east over Washington Square West",
        ),
        (
            "old-city-to-washington-square",
            (39.9500, -75.1455),
            "Old City (near 3rd & Chestnut) south-west to Washington Square",
        ),
        (
            "south-street-to-washington-square",
            (39.9420, -75.1470),
            "South Street (near 4th) north-west over Society Hill rowhouses",
        ),
    )
)


def philadelphia_conops(name: str | None = None) -> GeoConops:
    """A Philadelphia CONOPS by name; the first (the reproduction's) by default."""
    if name is None:
        return PHILADELPHIA_CONOPS[0]
    for conops in PHILADELPHIA_CONOPS:
        if conops.name == name:
            return conops
    known = ", ".join(c.name for c in PHILADELPHIA_CONOPS)
    raise KeyError(f"unknown Philadelphia CONOPS {name!r}; known: {known}")

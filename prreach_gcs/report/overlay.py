"""A hazard map as a web-map overlay: one PNG per outcome over its WGS84 bounds, and a legend.

The image is north up and east right, one pixel per grid cell (polygon maps are rasterised
with :func:`prreach_gcs.report.maps.raster`), coloured with matplotlib's ``cividis`` (readable
with every common colour-vision deficiency); cells where ``lambda = 0`` are transparent.
Over the few kilometres of a map the local frame's axis-aligned extent maps to a WGS84
rectangle within a metre, so the corners are its bounds.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import to_hex
from matplotlib.image import imsave

from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.report.maps import raster

__all__ = ["PALETTE", "overlay_legend", "overlay_png"]

PALETTE = "cividis"
LEGEND_STOPS = 9
OUTCOME_TITLES = {
    "person": "λ person: probability of striking a person if the vehicle comes down here",
    "building": "λ building: probability of hitting a building if the vehicle comes down here",
}


def _require_frame(named: NamedMap) -> None:
    if named.frame is None:
        raise MapDataError(f"map {named.name!r} is in {named.units}, not on the globe: no overlay")


def _image(named: NamedMap, outcome: str) -> np.ndarray:
    """``values[row, column]`` with row 0 the northern edge and column 0 the western one."""
    try:
        hazard = named.maps[outcome]
    except KeyError:
        raise MapDataError(
            f"map {named.name!r} has no {outcome!r} layer (it has {', '.join(named.maps)})"
        ) from None
    values = raster(hazard, named.extent)  # [iy, ix]: rows east, columns north
    return np.asarray(values, dtype=float).T[::-1, :]


def overlay_png(named: NamedMap, outcome: str) -> bytes:
    """The PNG of ``outcome``'s layer, scaled from 0 to the layer's maximum."""
    _require_frame(named)
    values = _image(named, outcome)
    peak = float(values.max()) or 1.0
    rgba = colormaps[PALETTE](values / peak)
    rgba[..., 3] = values > 0
    buffer = io.BytesIO()
    imsave(buffer, rgba, format="png")
    return buffer.getvalue()


def overlay_legend(named: NamedMap) -> dict[str, Any]:
    """Bounds ``[[south, west], [north, east]]``, palette stops and each layer's scale."""
    _require_frame(named)
    xmin, xmax, ymin, ymax = named.extent
    south_west, north_east = named.frame.to_wgs84([xmin, xmax], [ymin, ymax])[:, :2]
    cmap = colormaps[PALETTE]
    return {
        "name": named.name,
        "description": named.description,
        "sources": named.meta.get("sources"),
        "bounds": [south_west.tolist(), north_east.tolist()],
        "palette": [to_hex(cmap(x)) for x in np.linspace(0.0, 1.0, LEGEND_STOPS)],
        "layers": {
            outcome: {
                "title": OUTCOME_TITLES.get(outcome, f"λ {outcome}"),
                "units": "probability per crash (dimensionless); transparent where 0",
                "min": 0.0,
                "max": float(_image(named, outcome).max()),
            }
            for outcome in named.maps
        },
    }

"""Heatmaps of hazard maps (matplotlib), the right way up.

Real maps are in the local NED frame (x = north, y = east), so they are drawn with east to the
right and north up.  The paper's grids are in its own map units and drawn as the paper does,
x to the right and y up.  Polygon maps are rasterised with ``value_at`` for display only.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.image import AxesImage

from prreach_gcs.engine.hazard import Bounds, GridMap, HazardMap

__all__ = ["draw_map", "raster", "to_plot_xy"]


def raster(hazard_map: HazardMap, extent: Bounds, pixels: int = 600) -> np.ndarray:
    """``values[iy, ix]`` of ``hazard_map`` sampled at pixel centres over ``extent``."""
    if isinstance(hazard_map, GridMap) and tuple(hazard_map.extent) == tuple(extent):
        return hazard_map.values
    xmin, xmax, ymin, ymax = extent
    step = max(xmax - xmin, ymax - ymin) / pixels
    xs = np.arange(xmin + step / 2, xmax, step)
    ys = np.arange(ymin + step / 2, ymax, step)
    points = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return hazard_map.value_at(points).reshape(len(ys), len(xs))


def to_plot_xy(points: np.ndarray, ned: bool) -> np.ndarray:
    """Engine ``(x, y)`` to plot ``(horizontal, vertical)``: NED puts east across, north up."""
    points = np.asarray(points, dtype=float)
    return points[..., ::-1] if ned else points


def draw_map(
    ax: Axes,
    hazard_map: HazardMap,
    extent: Bounds,
    *,
    ned: bool,
    units: str,
    cmap: str = "magma_r",
    pixels: int = 600,
) -> AxesImage:
    """Draw ``hazard_map`` over ``extent`` on ``ax`` and label the axes; returns the image."""
    values = raster(hazard_map, extent, pixels)
    xmin, xmax, ymin, ymax = extent
    if ned:
        image = ax.imshow(
            values.T, origin="lower", extent=(ymin, ymax, xmin, xmax), cmap=cmap, vmin=0.0
        )
        ax.set_xlabel(f"east of home ({units})")
        ax.set_ylabel(f"north of home ({units})")
    else:
        image = ax.imshow(
            values, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap=cmap, vmin=0.0
        )
        ax.set_xlabel(f"x ({units})")
        ax.set_ylabel(f"y ({units})")
    ax.set_aspect("equal")
    return image

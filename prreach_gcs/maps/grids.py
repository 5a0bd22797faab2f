"""Regular grids: CSV / NumPy loaders and exact area-weighted aggregation of polygons.

Grids follow the engine's convention: ``values[iy, ix]`` over ``extent = (xmin, xmax, ymin,
ymax)``, rows from low ``y`` to high ``y``.  Aggregation is exact: a cell's value is the
area-weighted mean of the polygon values over the cell (overlaps add), computed from the
GEOS intersection areas of every (cell, polygon) pair an STRtree finds, so the integral of
the map over any union of cells is conserved to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import shapely

from prreach_gcs.engine.hazard import Bounds, GridMap
from prreach_gcs.inputs import (
    MAX_MAP_FILE_BYTES,
    FileTooLargeError,
    check_file_size,
    read_limited,
)
from prreach_gcs.maps.errors import MapDataError

__all__ = [
    "aggregate_to_grid",
    "cell_boxes",
    "check_lambda",
    "coverage_fraction",
    "grid_shape",
    "load_grid_csv",
    "load_grid_npy",
]


def load_grid_csv(path: str | Path, extent: Bounds) -> GridMap:
    """A grid map from a CSV of numbers, first row = lowest ``y`` (``origin='lower'``)."""
    source = str(path)
    try:
        rows = read_limited(source, MAX_MAP_FILE_BYTES).decode("utf-8").splitlines()
    except (FileTooLargeError, UnicodeDecodeError) as error:
        raise MapDataError(f"{source}: {error}") from None
    except OSError as error:
        raise MapDataError(f"{source}: cannot read the file ({error.strerror})") from error
    values = [_csv_row(source, number, line) for number, line in enumerate(rows, 1) if line.strip()]
    if not values:
        raise MapDataError(f"{source}: no rows of numbers")
    widths = {len(row) for row in values}
    if len(widths) != 1:
        raise MapDataError(f"{source}: rows have different numbers of columns {sorted(widths)}")
    return _grid(source, extent, np.array(values))


def _csv_row(source: str, number: int, line: str) -> list[float]:
    row = []
    for column, text in enumerate(line.split(","), 1):
        try:
            row.append(float(text))
        except ValueError:
            raise MapDataError(
                f"{source}: line {number}, column {column}: {text.strip()!r} is not a number"
            ) from None
    return row


def load_grid_npy(path: str | Path, extent: Bounds) -> GridMap:
    """A grid map from a 2-D ``.npy`` array (``values[iy, ix]``, rows from low ``y``)."""
    source = str(path)
    try:
        check_file_size(source, MAX_MAP_FILE_BYTES)
        values = np.load(source, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise MapDataError(f"{source}: not a readable .npy array ({error})") from error
    if values.ndim != 2 or not np.issubdtype(values.dtype, np.number):
        raise MapDataError(
            f"{source}: expected a 2-D numeric array, got {values.dtype} {values.shape}"
        )
    return _grid(source, extent, values.astype(float))


def _grid(source: str, extent: Bounds, values: np.ndarray) -> GridMap:
    return GridMap(extent, check_lambda(source, values))


def check_lambda(source: str, values: np.ndarray) -> np.ndarray:
    """``values`` if every one is a probability; else an error naming the first bad cell.

    ``lambda`` is the probability of the outcome given a crash there, so it lies in [0, 1]; a
    negative value would lower a route's risk and a huge one overflow it to infinity.
    """
    bad = np.argwhere(~(np.isfinite(values) & (values >= 0.0) & (values <= 1.0)))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        raise MapDataError(
            f"{source}: values must be finite and non-negative, at most 1 (lambda is a "
            f"probability); cell {list(index)} is {values[index]!r}"
        )
    return values


def grid_shape(extent: Bounds, cell_m: float) -> tuple[int, int]:
    """``(ny, nx)`` of the grid of cells of about ``cell_m`` covering ``extent`` exactly."""
    if not cell_m > 0.0:
        raise ValueError(f"cell size must be positive, got {cell_m}")
    xmin, xmax, ymin, ymax = extent
    return max(1, math.ceil((ymax - ymin) / cell_m - 1e-9)), max(
        1, math.ceil((xmax - xmin) / cell_m - 1e-9)
    )


def cell_boxes(extent: Bounds, shape: tuple[int, int]) -> np.ndarray:
    """The ``(ny, nx)`` array of cell rectangles of a grid."""
    xmin, xmax, ymin, ymax = extent
    ny, nx = shape
    x = np.linspace(xmin, xmax, nx + 1)
    y = np.linspace(ymin, ymax, ny + 1)
    return shapely.box(x[:-1][None, :], y[:-1][:, None], x[1:][None, :], y[1:][:, None])


def aggregate_to_grid(
    polygons: Sequence[shapely.Geometry] | np.ndarray,
    values: Sequence[float] | np.ndarray,
    extent: Bounds,
    shape: tuple[int, int],
) -> np.ndarray:
    """Area-weighted mean of piecewise-constant polygon values over each grid cell.

    ``cell value = sum_p value_p * area(cell ∩ p) / area(cell)``; overlapping polygons add
    (the :class:`~prreach_gcs.engine.hazard.PolygonMap` convention).  Returns
    ``values[iy, ix]``.
    """
    geoms = np.asarray(polygons, dtype=object)
    weights = np.asarray(values, dtype=float)
    if weights.shape != geoms.shape:
        raise ValueError(f"{geoms.size} polygons but {weights.size} values")
    cells = cell_boxes(extent, shape).ravel()
    cell_index, poly_index = shapely.STRtree(geoms).query(cells, predicate="intersects")
    overlap = shapely.area(shapely.intersection(cells[cell_index], geoms[poly_index]))
    total = np.bincount(cell_index, weights=overlap * weights[poly_index], minlength=cells.size)
    return (total / shapely.area(cells)).reshape(shape)


def coverage_fraction(
    footprints: Sequence[shapely.Geometry] | np.ndarray,
    extent: Bounds,
    shape: tuple[int, int],
) -> np.ndarray:
    """Fraction of each cell covered by the union of ``footprints`` (overlaps count once)."""
    # The union's parts are disjoint, so the aggregation's "overlaps add" sums exact areas.
    parts = shapely.get_parts(shapely.union_all(np.asarray(footprints, dtype=object)))
    return aggregate_to_grid(parts, np.ones(len(parts)), extent, shape)

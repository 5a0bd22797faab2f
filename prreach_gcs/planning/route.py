"""Lowest-risk routes between two fixed points: a shortest path over a risk-weighted lattice.

The mission's risk is, to first order, ``q / (v tau) x`` the line integral of the mean hazard
``lambda_bar`` under the footprint along the route (``q`` per risk step of ``tau`` seconds
at speed ``v``; see :mod:`prreach_gcs.service.assessment`).  So the route minimising

    cost = integral over the route of (lambda_bar(s) + w lambda_ref) ds

is the lowest-risk one with every metre priced at ``w`` times the original route's mean hazard
``lambda_ref`` (``w`` trades detours against risk).  ``lambda_bar`` is the sum over outcomes
of each map's exact mean over a square the size of the initial footprint, on a lattice of
``spacing_m``; Dijkstra (``scipy.sparse.csgraph``) runs over the lattice nodes inside the
corridor, with 16 neighbours per node (headings every 26.6 degrees at most), and the path
is then shortened by taking every straight shortcut that stays in the corridor and costs at
most ``tolerance`` more than the lattice path it replaces.  The full assessment then checks the
result.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from itertools import pairwise

import numpy as np
import shapely
from scipy.interpolate import RegularGridInterpolator
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from prreach_gcs.engine.hazard import GridMap, HazardMap

__all__ = ["HazardField", "RouteError", "lowest_risk_route", "route_cost", "square_means"]

# Lattice moves: the 8 king moves and the 8 knight moves (undirected: half of each).
MOVES = np.array([(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)])


MIN_PRICE = 1e-9  # per metre, so that among routes of equal hazard the shorter one wins


class RouteError(ValueError):
    """No route joins the two points inside the corridor."""


@dataclass(frozen=True)
class HazardField:
    """``lambda_bar`` (summed over outcomes) on a lattice; bilinear in between."""

    x: np.ndarray  # (nx,) node coordinates
    y: np.ndarray  # (ny,)
    values: np.ndarray  # (nx, ny)

    @classmethod
    def over(
        cls,
        maps: Mapping[str, HazardMap],
        bounds: tuple[float, float, float, float],
        spacing_m: float,
        footprint_half_m: float,
    ) -> HazardField:
        """Integrate every map exactly over a ``2 footprint_half_m`` square at each node."""
        xmin, xmax, ymin, ymax = bounds
        x = np.arange(xmin, xmax + spacing_m, spacing_m)
        y = np.arange(ymin, ymax + spacing_m, spacing_m)
        gx, gy = np.meshgrid(x, y, indexing="ij")
        centres = np.stack([gx, gy], axis=-1)
        values = sum(square_means(m, centres, footprint_half_m) for m in maps.values())
        # A summed-area table cancels large numbers: clear the rounding below zero.
        return cls(x, y, np.maximum(np.asarray(values, dtype=float), 0.0))

    @cached_property
    def _interpolate(self) -> RegularGridInterpolator:
        return RegularGridInterpolator(
            (self.x, self.y), self.values, bounds_error=False, fill_value=None
        )

    def at(self, points: np.ndarray) -> np.ndarray:
        return self._interpolate(np.asarray(points, dtype=float))


def square_means(hazard_map: HazardMap, centres: np.ndarray, half_m: float) -> np.ndarray:
    """Exact mean of the map over the axis-aligned square of half-width ``half_m`` at each
    of ``centres`` ``(..., 2)``.

    On a grid the integral from the grid's corner, ``F(x, y)``, is bilinear inside every cell,
    so interpolating it linearly between the cell corners is exact and a square's integral is
    ``F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0)`` (a summed-area table); other maps clip.
    """
    area = (2 * half_m) ** 2
    if not isinstance(hazard_map, GridMap):
        h = half_m
        corners = np.array([(-h, -h), (h, -h), (h, h), (-h, h)])  # counter-clockwise
        return hazard_map.integrate_polygons(centres[..., None, :] + corners) / area
    xe, ye = hazard_map.x_edges, hazard_map.y_edges
    cells = hazard_map.values.T * np.diff(xe)[:, None] * np.diff(ye)[None, :]  # (nx, ny)
    table = np.zeros((len(xe), len(ye)))
    table[1:, 1:] = cells.cumsum(axis=0).cumsum(axis=1)
    F = RegularGridInterpolator((xe, ye), table)

    def at(dx: float, dy: float) -> np.ndarray:
        x = np.clip(centres[..., 0] + dx, xe[0], xe[-1])  # lambda is zero off the grid
        y = np.clip(centres[..., 1] + dy, ye[0], ye[-1])
        return F(np.stack([x, y], axis=-1))

    h = half_m
    return (at(h, h) - at(-h, h) - at(h, -h) + at(-h, -h)) / area


def route_cost(field: HazardField, route: np.ndarray, length_price: float) -> float:
    """``integral (lambda_bar + length_price) ds`` along the polyline ``route`` ``(n, 2)``."""
    step = 0.5 * float(field.x[1] - field.x[0])
    total = 0.0
    for a, b in pairwise(route):
        length = float(np.linalg.norm(b - a))
        if length == 0:
            continue
        n = max(2, int(np.ceil(length / step)) + 1)
        samples = field.at(a + np.linspace(0, 1, n)[:, None] * (b - a))
        total += length * (float(np.trapezoid(samples, dx=1.0 / (n - 1))) + length_price)
    return total


def lowest_risk_route(
    field: HazardField,
    start: np.ndarray,
    goal: np.ndarray,
    corridor: shapely.Geometry,
    *,
    length_price: float,
    tolerance: float = 0.02,
) -> np.ndarray:
    """The smoothed lowest-cost polyline from ``start`` to ``goal`` inside ``corridor``.

    Raises
    ------
    RouteError
        When the corridor's lattice does not connect the two points.
    """
    gx, gy = np.meshgrid(field.x, field.y, indexing="ij")
    inside = shapely.contains_xy(corridor, gx, gy)
    ids = -np.ones(gx.shape, dtype=int)
    ids[inside] = np.arange(int(inside.sum()))
    nodes = np.stack([gx[inside], gy[inside]], axis=1)
    rows, cols, weights = [], [], []
    node_values = field.values[inside]
    for di, dj in MOVES:
        a, b = _shifted_pairs(ids, di, dj)
        keep = (a >= 0) & (b >= 0)
        a, b = a[keep], b[keep]
        length = float(np.hypot(di * (field.x[1] - field.x[0]), dj * (field.y[1] - field.y[0])))
        mid = field.at(0.5 * (nodes[a] + nodes[b]))
        la, lb = node_values[a], node_values[b]
        rows.append(a)
        cols.append(b)
        # Edges must weigh more than nothing: csgraph drops zero ones.
        hazard = np.maximum((la + 4 * mid + lb) / 6, 0.0)
        weights.append(length * (hazard + length_price + MIN_PRICE))
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(len(nodes), len(nodes)),
    ).tocsr()
    source, target = (_nearest(nodes, p) for p in (start, goal))
    distance, previous = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if not np.isfinite(distance[target]):
        raise RouteError("the corridor does not connect the fixed points on the lattice")
    path = [target]
    while path[-1] != source:
        path.append(int(previous[path[-1]]))
    lattice = np.vstack([start, nodes[path[::-1]][1:-1], goal])
    return _shortcut(field, lattice, corridor, length_price, tolerance)


def _shifted_pairs(ids: np.ndarray, di: int, dj: int) -> tuple[np.ndarray, np.ndarray]:
    """Node ids of every lattice pair ``(i, j) -> (i + di, j + dj)`` inside the array."""
    nx, ny = ids.shape
    i0, i1 = max(0, -di), nx - max(0, di)
    j0, j1 = max(0, -dj), ny - max(0, dj)
    a = ids[i0:i1, j0:j1]
    b = ids[i0 + di : i1 + di, j0 + dj : j1 + dj]
    return a.ravel(), b.ravel()


def _nearest(nodes: np.ndarray, point: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(nodes - point, axis=1)))


def _shortcut(
    field: HazardField,
    path: np.ndarray,
    corridor: shapely.Geometry,
    length_price: float,
    tolerance: float,
) -> np.ndarray:
    """Replace runs of the path by the longest straight segment no costlier (by
    ``tolerance``) that stays in the corridor."""
    step_costs = np.array([route_cost(field, path[i : i + 2], length_price)
                           for i in range(len(path) - 1)])  # fmt: skip
    prefix = np.concatenate([[0.0], np.cumsum(step_costs)])
    kept = [0]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1:
            segment = path[[i, j]]
            if shapely.contains(corridor, shapely.LineString(segment)) and route_cost(
                field, segment, length_price
            ) <= (prefix[j] - prefix[i]) * (1 + tolerance):
                break
            j -= 1
        kept.append(j)
        i = j
    return path[kept]

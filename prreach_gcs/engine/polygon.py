"""Calculus on polygons shared by every integrand (polynomial surrogate, exact grid).

Reynolds' transport theorem: moving a polygon's boundary with velocity ``V`` changes the
integral of ``f`` over it by the boundary integral of ``f V . n``.  With vertices ``v_j`` and
edge ``e_j = v_{j+1} - v_j`` (outward normal ``(e_y, -e_x)``, length included, for a
counter-clockwise polygon), the velocity along the edge interpolates the two vertices', so

    d integral / d v_j = a_j n_j + b_{j-1} n_{j-1},

where ``a_j = int_0^1 f(v_j + t e_j) (1 - t) dt`` and ``b_j = int_0^1 f(v_j + t e_j) t dt``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = [
    "DifferentiableIntegrand",
    "PolygonIntegrand",
    "closed",
    "edge_normals",
    "signed_areas",
    "transport_gradient",
]


class PolygonIntegrand(Protocol):
    """Something whose integral over a batch of polygons ``(..., n, 2)`` can be taken."""

    def integrate_polygons(self, vertices: np.ndarray, anchor: np.ndarray) -> np.ndarray: ...


class DifferentiableIntegrand(PolygonIntegrand, Protocol):
    """An integrand that also gives d(integral)/d(vertices) of counter-clockwise polygons."""

    def polygon_integral_gradient(self, vertices: np.ndarray) -> np.ndarray: ...


def closed(values: np.ndarray) -> np.ndarray:
    """Per-vertex values ``(..., n, k)`` with the first vertex repeated at the end, so that
    ``[..., :-1, :]`` and ``[..., 1:, :]`` are each vertex and its successor (views, no copies;
    quicker than ``np.roll`` in the hot loop)."""
    return np.concatenate([values, values[..., :1, :]], axis=-2)


def signed_areas(vertices: np.ndarray) -> np.ndarray:
    """Shoelace areas of polygons ``(..., n, 2)``, positive for counter-clockwise ones."""
    ring = closed(vertices)
    x0, y0 = ring[..., :-1, 0], ring[..., :-1, 1]
    x1, y1 = ring[..., 1:, 0], ring[..., 1:, 1]
    return 0.5 * np.sum(x0 * y1 - y0 * x1, axis=-1)


def edge_normals(vertices: np.ndarray) -> np.ndarray:
    """Outward normals (times edge length) of the edges ``v_j -> v_{j+1}`` of CCW polygons."""
    edge = np.diff(closed(vertices), axis=-2)
    return np.stack([edge[..., 1], -edge[..., 0]], axis=-1)


def transport_gradient(
    vertices: np.ndarray, weight_start: np.ndarray, weight_end: np.ndarray
) -> np.ndarray:
    """d(integral)/d(vertices) from the per-edge weights ``a_j`` (start) and ``b_j`` (end)."""
    normal = edge_normals(vertices)
    return weight_start[..., None] * normal + np.roll(weight_end[..., None] * normal, 1, axis=-2)

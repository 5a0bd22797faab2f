"""Zonotopes ``Z = c + G b, b in [-1, 1]^g`` (generators are the columns of ``G``).

Operations follow Althoff, "Reachability analysis and its application to the safety
assessment of autonomous cars" (TU Munich, 2010) and Girard, "Reachability of uncertain
linear systems using zonotopes" (HSCC 2005).  Two-dimensional footprints use the classic
angular sort of the generators (the polygon is the sum of segments) and the area formula of
McMullen, ``area = 4 sum_{i<j} |det(g_i, g_j)|``, equal to the shoelace area of that polygon.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from prreach_gcs.engine.errors import DimensionError, GeometryError, NonFiniteError

__all__ = ["Zonotope", "polygon_area", "zonotope_area", "zonotope_polygon"]


@dataclass(frozen=True, eq=False)
class Zonotope:
    """An immutable zonotope; ``generators`` has shape ``(n, g)``, ``g`` may be zero."""

    center: np.ndarray
    generators: np.ndarray

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float)
        generators = np.asarray(self.generators, dtype=float)
        if center.ndim != 1 or center.size == 0:
            raise DimensionError(
                f"zonotope center must be a non-empty vector, got shape {center.shape}"
            )
        if generators.size == 0:
            generators = np.zeros((center.size, 0))
        if generators.ndim != 2 or generators.shape[0] != center.size:
            raise DimensionError(
                "Incompatible dimensions of zonotope generators; expected "
                f"({center.size}, g) but found {generators.shape}"
            )
        if not (np.all(np.isfinite(center)) and np.all(np.isfinite(generators))):
            raise NonFiniteError("zonotope center or generators contain NaN or infinity")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "generators", generators)

    # -- named constructors ------------------------------------------------------------
    @classmethod
    def point(cls, center: np.ndarray) -> Zonotope:
        """A single point (no generators)."""
        center = np.asarray(center, dtype=float)
        return cls(center, np.zeros((center.size, 0)))

    @classmethod
    def from_box(cls, center: np.ndarray, half_widths: np.ndarray) -> Zonotope:
        """An axis-aligned box; zero half-widths add no generator."""
        center = np.asarray(center, dtype=float)
        half_widths = np.broadcast_to(np.asarray(half_widths, dtype=float), center.shape)
        if np.any(half_widths < 0):
            raise GeometryError(f"box half-widths must be non-negative, got {half_widths}")
        axes = np.flatnonzero(half_widths > 0)
        generators = np.zeros((center.size, axes.size))
        generators[axes, np.arange(axes.size)] = half_widths[axes]
        return cls(center, generators)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Zonotope:
        """Inverse of :meth:`to_dict` (generators listed as columns)."""
        center = np.asarray(data["center"], dtype=float)
        columns = np.asarray(data.get("generators", []), dtype=float)
        generators = columns.T if columns.size else np.zeros((center.size, 0))
        return cls(center, generators)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form: ``{"center": [...], "generators": [[column], ...]}``."""
        return {"center": self.center.tolist(), "generators": self.generators.T.tolist()}

    # -- properties --------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.center.size)

    @property
    def n_generators(self) -> int:
        return int(self.generators.shape[1])

    @property
    def order(self) -> float:
        return self.n_generators / self.dim

    def interval_half_widths(self) -> np.ndarray:
        """Half-widths of the smallest axis-aligned box containing the zonotope."""
        return np.abs(self.generators).sum(axis=1)

    def contains(self, points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Membership of each row of ``points``, by a small linear program per point.

        Minimises the largest residual ``|G b - (p - c)|`` over ``b`` in the unit box (always
        feasible, so no solver infeasibility verdicts to trust) and accepts the point when that
        residual is at most ``tol`` times the zonotope's scale.  For tests and diagnostics.
        """
        from scipy.optimize import linprog

        points = np.atleast_2d(np.asarray(points, dtype=float))
        n, g = self.generators.shape
        scale = max(1.0, float(np.abs(self.generators).sum()))
        if g == 0:
            return np.all(np.abs(points - self.center) <= tol * scale, axis=1)
        # Variables (b, t): minimise t subject to -t <= G b - d <= t.
        cost = np.zeros(g + 1)
        cost[-1] = 1.0
        ones = np.ones((n, 1))
        A_ub = np.block([[self.generators, -ones], [-self.generators, -ones]])
        bounds = [(-1.0, 1.0)] * g + [(0.0, None)]
        result = []
        for p in points:
            d = p - self.center
            lp = linprog(
                cost, A_ub=A_ub, b_ub=np.concatenate([d, -d]), bounds=bounds, method="highs"
            )
            result.append(lp.status == 0 and lp.fun <= tol * scale)
        return np.array(result)

    # -- set operations ----------------------------------------------------------------
    def linear_map(self, matrix: np.ndarray) -> Zonotope:
        """``M Z = {M x : x in Z}`` (exact)."""
        matrix = np.asarray(matrix, dtype=float)
        if matrix.ndim != 2 or matrix.shape[1] != self.dim:
            raise DimensionError(
                f"Incompatible dimensions of map; expected (m, {self.dim}) but found {matrix.shape}"
            )
        return Zonotope(matrix @ self.center, matrix @ self.generators)

    def translate(self, offset: np.ndarray) -> Zonotope:
        return Zonotope(self.center + np.asarray(offset, dtype=float), self.generators)

    def minkowski_sum(self, other: Zonotope) -> Zonotope:
        """``Z1 (+) Z2``: centres add, generators concatenate (exact)."""
        if other.dim != self.dim:
            raise DimensionError(
                f"Minkowski sum of zonotopes of dimension {self.dim} and {other.dim}"
            )
        return Zonotope(self.center + other.center, np.hstack([self.generators, other.generators]))

    def project(self, axes: tuple[int, ...] = (0, 1)) -> Zonotope:
        """Projection on the given state axes (e.g. the (x, y) footprint)."""
        return Zonotope(self.center[list(axes)], self.generators[list(axes), :])

    def reduce_order(self, order: float, method: Literal["girard"] = "girard") -> Zonotope:
        """Over-approximate by a zonotope of at most ``order * dim`` generators.

        Girard (2005): keep the generators with the largest ``||g||_1 - ||g||_inf`` and replace
        the rest by their interval hull, a box with half-widths ``sum |g|`` (absolute values, not
        signed sums: the signed sum under-approximates).  Returns ``self`` unchanged when the
        zonotope is already within the requested order.
        """
        if method != "girard":
            raise ValueError(f"unknown reduction method {method!r}; available: 'girard'")
        n = self.dim
        max_generators = int(np.floor(order * n))
        if max_generators < n:
            raise GeometryError(f"reduction order must be at least 1, got {order}")
        if self.n_generators <= max_generators:
            return self
        g = self.generators
        score = np.abs(g).sum(axis=0) - np.abs(g).max(axis=0)
        keep_count = max_generators - n
        ranked = np.argsort(score)[::-1]
        kept = g[:, ranked[:keep_count]]
        boxed = np.diag(np.abs(g[:, ranked[keep_count:]]).sum(axis=1))
        return Zonotope(self.center, np.hstack([kept, boxed]))

    def sample(self, count: int, rng: np.random.Generator, vertices: bool = False) -> np.ndarray:
        """Random points inside (``vertices=True``: random vertices, on the boundary)."""
        shape = (count, self.n_generators)
        b = rng.choice([-1.0, 1.0], size=shape) if vertices else rng.uniform(-1.0, 1.0, size=shape)
        return self.center + b @ self.generators.T


def zonotope_polygon(center: np.ndarray, generators: np.ndarray) -> np.ndarray:
    """Vertices (counter-clockwise, ``(2 g, 2)``) of a 2-D zonotope ``c + G b``.

    Every generator is turned to point into the upper half plane, sorted by angle, and the
    polygon is walked as ``v_0 = c - sum g`` plus the cumulative sums of ``2 g`` in that order,
    then back with the same edges negated.  Zero generators give repeated vertices, which do not
    change areas or integrals.
    """
    generators = np.asarray(generators, dtype=float)
    if generators.ndim != 2 or generators.shape[0] != 2:
        raise DimensionError(f"expected 2-D generators of shape (2, g), found {generators.shape}")
    flip = (generators[1] < 0) | ((generators[1] == 0) & (generators[0] < 0))
    upper = np.where(flip, -generators, generators)
    order = np.argsort(np.arctan2(upper[1], upper[0]))
    edges = 2.0 * upper[:, order].T
    start = np.asarray(center, dtype=float) - upper.sum(axis=1)
    forward = start + np.cumsum(edges, axis=0)
    backward = forward[-1] - np.cumsum(edges, axis=0)
    return np.vstack([start, forward[:-1], forward[-1:], backward[:-1]])


def polygon_area(vertices: np.ndarray) -> float:
    """Shoelace area of a simple polygon given as ``(n, 2)`` vertices in order."""
    x, y = vertices[:, 0], vertices[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def zonotope_area(generators: np.ndarray) -> float:
    """Exact area of a 2-D zonotope, McMullen's ``4 sum_{i<j} |det(g_i, g_j)|``."""
    generators = np.asarray(generators, dtype=float)
    if generators.ndim != 2 or generators.shape[0] != 2:
        raise DimensionError(f"expected 2-D generators of shape (2, g), found {generators.shape}")
    dets = np.abs(np.outer(generators[0], generators[1]) - np.outer(generators[1], generators[0]))
    return float(2.0 * dets.sum())  # the full matrix counts every pair twice

"""Polynomial surrogate of a hazard map, integrated exactly over polygons.

The paper approximates ``lambda * 1_H`` by a polynomial written as sums of powers of linear
forms and integrates it over simplices with Theorem 1 of Baldoni, Berline, De Loera, Koeppe,
Vergne, "How to integrate a polynomial over a simplex" (Math. Comp. 80, 2011):

    integral over a d-simplex S of (l . x)^m = d! vol(S) m! / (m + d)! * h_m(l . s_0, ..., l . s_d)

where ``h_m`` is the complete homogeneous symmetric polynomial of degree ``m`` in the values of
the linear form at the vertices.  One linear form per degree (as printed in the paper) cannot
represent a general polynomial; with ``m + 1`` distinct fixed directions for each degree ``m``
the powers span every homogeneous polynomial of degree ``m``, so the fit is a complete, linear
least-squares problem.

Gradients of polygon integrals with respect to the vertices use Reynolds' transport theorem:
moving the boundary with velocity ``V`` changes the integral by the boundary integral of
``f V . n``.  On a polygon edge that is a one-dimensional polynomial integral, computed exactly
with Gauss-Legendre quadrature of sufficient order.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from prreach_gcs.engine.errors import ArgumentError, GeometryError, check_matrix
from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.engine.polygon import closed, transport_gradient

__all__ = ["FitReport", "PolynomialSurrogate", "fit_surrogate"]


def _directions(degree: int) -> list[np.ndarray]:
    """For each degree ``m``, ``m + 1`` unit directions at angles ``j pi / (m + 1)``."""
    out = []
    for m in range(degree + 1):
        angles = np.arange(m + 1) * np.pi / (m + 1)
        out.append(np.column_stack([np.cos(angles), np.sin(angles)]))
    return out


@dataclass(frozen=True)
class FitReport:
    """How well a surrogate matches the exact map on the fit samples."""

    degree: int
    domain: Bounds
    n_samples: int
    r2: float
    max_abs_error: float
    mean_abs_error: float
    max_value: float

    def to_dict(self) -> dict:
        return {
            "degree": self.degree,
            "domain": list(self.domain),
            "n_samples": self.n_samples,
            "r2": self.r2,
            "max_abs_error": self.max_abs_error,
            "mean_abs_error": self.mean_abs_error,
            "max_value": self.max_value,
        }


class PolynomialSurrogate:
    """``f(x) = sum_m sum_j c_{m,j} (l_{m,j} . (x - center) / scale)^m``.

    Coordinates are centred and scaled to the fit domain so that the powers stay well
    conditioned; integrals are taken back to engine units by the Jacobian ``scale**2``.
    """

    def __init__(
        self,
        degree: int,
        center: np.ndarray,
        scale: float,
        coefficients: np.ndarray,
        domain: Bounds | None = None,
    ):
        if degree < 0:
            raise ArgumentError(f"surrogate degree must be >= 0, got {degree}")
        self.degree = int(degree)
        self.center = check_matrix("surrogate center", center, (2,))
        if not (np.isfinite(scale) and scale > 0):
            raise GeometryError(f"surrogate scale must be positive, got {scale}")
        self.scale = float(scale)
        # Where the fit means something (None: unknown); outside it the polynomial extrapolates.
        self.domain = domain
        self.directions = _directions(self.degree)
        n_terms = sum(len(d) for d in self.directions)
        self.coefficients = check_matrix("surrogate coefficients", coefficients, (n_terms,))
        self._split = np.cumsum([len(d) for d in self.directions])[:-1]
        self._monomials = self._monomial_form()
        self._all_directions = np.vstack(self.directions)
        self._term_slices = [
            slice(int(m * (m + 1) // 2), int((m + 1) * (m + 2) // 2))
            for m in range(self.degree + 1)
        ]
        self._term_degree = np.concatenate(
            [np.full(len(d), m) for m, d in enumerate(self.directions)]
        )
        # Baldoni's constant for triangles (d = 2) is 2! m! / (m + 2)! = 2 / ((m + 1)(m + 2)).
        self._term_weight = (
            self.coefficients * 2.0 / ((self._term_degree + 1) * (self._term_degree + 2))
        )
        n_gauss = self.degree // 2 + 2  # exact for the degree + 1 edge integrands
        nodes, weights = np.polynomial.legendre.leggauss(n_gauss)
        self._gauss_t = 0.5 * (nodes + 1.0)
        self._gauss_w = 0.5 * weights

    # -- evaluation --------------------------------------------------------------------
    def _normalise(self, points: np.ndarray) -> np.ndarray:
        return (points - self.center) / self.scale

    def _coefficients_by_degree(self) -> list[np.ndarray]:
        return np.split(self.coefficients, self._split)

    def basis(self, points: np.ndarray) -> np.ndarray:
        """Basis functions at ``(..., 2)`` points, shape ``(..., n_terms)``."""
        xn = self._normalise(np.asarray(points, dtype=float))
        return np.concatenate([(xn @ d.T) ** m for m, d in enumerate(self.directions)], axis=-1)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """``f`` at ``(..., 2)`` points, from the monomial form (the hot path of gradients)."""
        xn = self._normalise(np.asarray(points, dtype=float))
        x_powers = [np.ones(xn.shape[:-1])]
        y_powers = [np.ones(xn.shape[:-1])]
        for _ in range(self.degree):
            x_powers.append(x_powers[-1] * xn[..., 0])
            y_powers.append(y_powers[-1] * xn[..., 1])
        total = np.zeros(xn.shape[:-1])
        for (i, j), c in self._monomials.items():
            total = total + c * (x_powers[i] * y_powers[j])
        return total

    def _monomial_form(self) -> dict[tuple[int, int], float]:
        """``{(i, j): c}`` with ``f = sum c x^i y^j`` in normalised coordinates."""
        monomials: dict[tuple[int, int], float] = {}
        for m, (dirs, coef) in enumerate(
            zip(self.directions, self._coefficients_by_degree(), strict=True)
        ):
            for (lx, ly), c in zip(dirs, coef, strict=True):
                for i in range(m + 1):
                    key = (i, m - i)
                    monomials[key] = monomials.get(key, 0.0) + c * comb(m, i) * lx**i * ly ** (
                        m - i
                    )
        return monomials

    # -- exact integrals ---------------------------------------------------------------
    def integrate_triangles(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Integral over triangles ``(a, b, c)`` (arrays ``(..., 2)``), signed by orientation."""
        powers = [self._powers(self._linear_forms(p)) for p in (a, b, c)]
        return self._baldoni(*powers, self._signed_area(a, b, c))

    def integrate_polygons(self, vertices: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        """Integrals over polygons ``vertices`` ``(..., n, 2)`` (closed implicitly).

        Triangulates each polygon as a fan from ``anchor`` ``(..., 2)``; with signed triangle
        areas the result is exact for any anchor and any simple polygon.  The linear forms and
        their powers are evaluated once per vertex and shared by the two triangles each vertex
        belongs to.
        """
        ring = closed(np.asarray(vertices, dtype=float))
        anchor = np.asarray(anchor, dtype=float)[..., None, :]
        at_ring = self._powers(self._linear_forms(ring))
        at_vertices = [p[..., :-1, :] for p in at_ring]
        at_next = [p[..., 1:, :] for p in at_ring]
        at_anchor = self._powers(self._linear_forms(anchor))
        area = self._signed_area(anchor, ring[..., :-1, :], ring[..., 1:, :])
        return self._baldoni(at_anchor, at_vertices, at_next, area).sum(axis=-1)

    def _linear_forms(self, points: np.ndarray) -> np.ndarray:
        """``l . x`` for every basis direction, ``(..., n_terms)``, in normalised coordinates."""
        return self._normalise(np.asarray(points, dtype=float)) @ self._all_directions.T

    def _powers(self, values: np.ndarray) -> list[np.ndarray]:
        """``[v, v^2, ..., v^M]``."""
        out = [values]
        for _ in range(self.degree - 1):
            out.append(out[-1] * values)
        return out

    def _signed_area(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Signed triangle areas in normalised coordinates."""
        e1, e2 = (np.asarray(b) - a) / self.scale, (np.asarray(c) - a) / self.scale
        return 0.5 * (e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0])

    def _baldoni(self, pa: list, pb: list, pc: list, area: np.ndarray) -> np.ndarray:
        """Baldoni et al., Theorem 1 (d = 2), summed over the basis, back in engine units.

        ``integral of (l . x)^m over S = 2 vol(S) m! / (m + 2)! * h_m(l . a, l . b, l . c)``,
        with ``h_m`` from the power sums ``p_i = a^i + b^i + c^i`` by Newton's identities
        ``m h_m = sum_{i=1..m} p_i h_{m-i}``.  Each term needs ``h`` of its own degree only.
        """
        shape = np.broadcast_shapes(pa[0].shape, pb[0].shape, pc[0].shape)
        total = np.full(shape[:-1], self._term_weight[0])  # degree 0: h_0 = 1
        power_sums = [pa[i] + pb[i] + pc[i] for i in range(self.degree)]
        h = [np.ones(shape)]
        for m in range(1, self.degree + 1):
            h.append(sum(power_sums[i - 1] * h[m - i] for i in range(1, m + 1)) / m)
            own = self._term_slices[m]
            total = total + h[m][..., own] @ self._term_weight[own]
        return total * area * self.scale**2

    def polygon_integral_gradient(self, vertices: np.ndarray) -> np.ndarray:
        """d(integral over counter-clockwise polygons)/d(vertices), same shape as ``vertices``.

        Reynolds transport (:mod:`prreach_gcs.engine.polygon`); the edge integrals of the
        polynomial are exact with Gauss-Legendre quadrature of sufficient order.
        """
        edge = np.diff(closed(vertices), axis=-2)
        t = self._gauss_t
        points = vertices[..., None, :] + t[:, None] * edge[..., None, :]  # (..., n, q, 2)
        values = self(points)  # (..., n, q)
        weight_end = (values * (self._gauss_w * t)).sum(axis=-1)
        weight_start = (values * self._gauss_w).sum(axis=-1) - weight_end
        return transport_gradient(vertices, weight_start, weight_end)

    # -- persistence -------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "kind": "powers_of_linear_forms",
            "degree": self.degree,
            "center": self.center.tolist(),
            "scale": self.scale,
            "directions_deg": [
                np.degrees(np.arctan2(d[:, 1], d[:, 0])).tolist() for d in self.directions
            ],
            "coefficients": self.coefficients.tolist(),
            "domain": None if self.domain is None else list(self.domain),
        }

    @classmethod
    def from_dict(cls, data: dict) -> PolynomialSurrogate:
        domain = data.get("domain")  # absent from records written before it was kept
        return cls(
            int(data["degree"]),
            np.asarray(data["center"]),
            float(data["scale"]),
            np.asarray(data["coefficients"]),
            None if domain is None else tuple(float(v) for v in domain),
        )


def fit_surrogate(
    hazard_map: HazardMap,
    degree: int = 3,
    domain: Bounds | None = None,
    resolution: int = 200,
) -> tuple[PolynomialSurrogate, FitReport]:
    """Least-squares fit of ``lambda * 1_H`` on a ``resolution x resolution`` grid of samples.

    ``domain`` must cover every footprint the surrogate will be integrated over: outside it the
    polynomial extrapolates and means nothing.  The map is zero outside its own bounds, so a
    domain larger than the map teaches the polynomial those zeros (as in the paper, where the
    CONOPS starts and ends off the map).
    """
    if resolution < 2:
        raise ArgumentError(f"fit resolution must be at least 2, got {resolution}")
    xmin, xmax, ymin, ymax = domain if domain is not None else hazard_map.bounds
    if not (xmax > xmin and ymax > ymin):
        raise GeometryError(f"fit domain {(xmin, xmax, ymin, ymax)} is empty")
    xs = xmin + (np.arange(resolution) + 0.5) * (xmax - xmin) / resolution
    ys = ymin + (np.arange(resolution) + 0.5) * (ymax - ymin) / resolution
    points = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    target = hazard_map.value_at(points)

    center = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
    scale = max(xmax - xmin, ymax - ymin) / 2
    n_terms = sum(m + 1 for m in range(degree + 1))
    template = PolynomialSurrogate(degree, center, scale, np.zeros(n_terms))
    coefficients, *_ = np.linalg.lstsq(template.basis(points), target, rcond=None)
    domain = (float(xmin), float(xmax), float(ymin), float(ymax))
    surrogate = PolynomialSurrogate(degree, center, scale, coefficients, domain)

    residual = surrogate(points) - target
    variance = float(np.sum((target - target.mean()) ** 2))
    report = FitReport(
        degree=degree,
        domain=domain,
        n_samples=int(points.shape[0]),
        r2=1.0 - float(np.sum(residual**2)) / variance if variance > 0 else 1.0,
        max_abs_error=float(np.max(np.abs(residual))),
        mean_abs_error=float(np.mean(np.abs(residual))),
        max_value=float(np.max(target)),
    )
    return surrogate, report

"""Fewer vertices for the same footprint: merging parallel generators of 2-D zonotopes.

A footprint ``c + sum_i g_i [-1, 1]`` with ``g`` generators is a polygon of ``2 g`` vertices,
and the exact map integral costs one boundary piece per edge.  Generators along one direction
add: ``a [-1, 1] + b [-1, 1] = (a + b) [-1, 1]`` when ``a`` and ``b`` are parallel and point the
same way.  The wind cause's footprints hold one block of gust generators per risk step (152 at
``T = 25``), and with gains that keep x and y decoupled (the LQR's and PRR's) all of them lie
along x or y up to rounding (components of 1e-20 beside 1e-4): merged, each footprint is the
rectangle it is, with 4 vertices instead of 304.

Generators that are parallel only to rounding are merged when the merged zonotope ``Z'`` (which
lies inside ``Z``) loses at most ``rtol`` of ``Z``'s area; otherwise the step keeps its own
generators.  A zonotope's area is ``4 sum_{i<j} |g_i x g_j|``, so the loss is exact up to
rounding, and for any density ``0 <= lambda <= lambda_max`` the mean over the footprint moves by
at most ``2 lambda_max loss / area`` (see :func:`coalesce_steps`).

A merged zonotope also lies within a known distance of the original (what a geofence check
needs, :mod:`prreach_gcs.service.fence_check`): write each generator of a run as
``g_i = a_i d + b_i d_perp`` along the unit direction ``d`` of the run's sum, where the
``b_i`` (with the run's signs) sum to zero; then for every unit ``u`` the support functions
differ by ``h_Z(u) - h_Z'(u) <= sum_i |b_i| = sum_i |g_i x d|``, which bounds the Hausdorff
distance (the step's *gap*).
"""

from __future__ import annotations

import numpy as np

__all__ = ["COALESCE_RTOL", "coalesce_steps", "zonotope_areas"]

COALESCE_RTOL = 1e-13  # largest relative area a merge may lose
PARALLEL_SINE = 1e-9  # generators this close in direction are candidates for a merge


def zonotope_areas(generators: np.ndarray) -> np.ndarray:
    """Areas ``4 sum_{i<j} |g_i x g_j|`` of 2-D zonotopes with generators ``(..., 2, g)``."""
    x, y = generators[..., 0, :], generators[..., 1, :]
    cross = np.abs(x[..., :, None] * y[..., None, :] - y[..., :, None] * x[..., None, :])
    return 2.0 * cross.sum(axis=(-2, -1))  # the full matrix counts every pair twice


def _merged(generators: np.ndarray) -> tuple[np.ndarray, float]:
    """One step's ``(2, g)`` generators with zero columns dropped and near-parallel runs summed
    (each turned into the upper half plane first, so that parallel ones point the same way),
    and the gap (see the module's docstring); with nothing to sum, the non-zero generators as
    they were (gap 0)."""
    kept = generators[:, np.any(generators != 0.0, axis=0)]
    if kept.shape[1] < 2:
        return kept, 0.0
    g = kept
    flip = (g[1] < 0) | ((g[1] == 0) & (g[0] < 0))
    g = np.where(flip, -g, g)
    g = g[:, np.argsort(np.arctan2(g[1], g[0]), kind="stable")]
    unit = g / np.linalg.norm(g, axis=0)
    # A new run starts where the direction turns by more than PARALLEL_SINE.
    turn = np.abs(unit[0, :-1] * unit[1, 1:] - unit[1, :-1] * unit[0, 1:]) > PARALLEL_SINE
    run = np.concatenate([[0], np.cumsum(turn)])
    sums = np.zeros((2, int(run[-1]) + 1))
    np.add.at(sums.T, run, g.T)
    # Directions just below pi are parallel to those just above 0 (opposite after the flip).
    first, last = sums[:, 0] / np.linalg.norm(sums[:, 0]), sums[:, -1] / np.linalg.norm(sums[:, -1])
    if sums.shape[1] > 1 and abs(first[0] * last[1] - first[1] * last[0]) <= PARALLEL_SINE:
        run = np.where(run == run[-1], 0, run)
        sums = np.concatenate([sums[:, :1] - sums[:, -1:], sums[:, 1:-1]], axis=1)
    if sums.shape[1] == kept.shape[1]:
        return kept, 0.0
    d = sums[:, run] / np.linalg.norm(sums[:, run], axis=0)
    return sums, float(np.abs(g[0] * d[1] - g[1] * d[0]).sum())


def coalesce_steps(
    generators: np.ndarray, rtol: float = COALESCE_RTOL
) -> tuple[np.ndarray, float, np.ndarray]:
    """Footprint generators ``(S, 2, g)`` with parallel ones merged, padded with zero columns to
    the widest step, the largest relative area lost by a merge kept (at most ``rtol``), and
    each step's gap ``(S,)``: the merged footprint is within it of the original.

    A zero column adds a zero-length edge, which every polygon integral counts as nothing.
    """
    merged = [_merged(step) for step in generators]
    original = zonotope_areas(generators)
    kept = []
    gaps = np.zeros(len(generators))
    worst = 0.0
    for index, (step, (candidate, gap), area) in enumerate(
        zip(generators, merged, original, strict=True)
    ):
        loss = (area - float(zonotope_areas(candidate))) / area if area > 0 else 0.0
        if abs(loss) <= rtol:
            kept.append(candidate)
            gaps[index] = gap
            worst = max(worst, abs(loss))
        else:
            kept.append(step)
    width = max(1, max(k.shape[1] for k in kept))
    out = np.zeros((len(kept), 2, width))
    for index, step in enumerate(kept):
        out[index, :, : step.shape[1]] = step
    return out, worst, gaps

"""Evaluation of gains, apart from the optimiser: risks, thresholds and what a result claims.

Everything a result is judged by lives here: step risks of a gain matrix with any integrand
(the optimiser's surrogate, or the exact map: a grid by Green's theorem, polygons by clipping),
the paper's thresholds ``r_k`` (step risks of the nominal LQR with no hazard, computed on the
exact map), and the check of a candidate gain set against them.

A gain set carries one of three claims (:class:`Claim`), always about the exact map:

* ``meets_thresholds``: every step's exact risk is at or below its threshold and the closed
  loop is stable (spectral radius within
  :func:`~prreach_gcs.engine.dynamics.radius_bound`, the decay margin the optimiser
  enforces; the paper's guarantee, made on the map as given);
* ``improves_on_current``: the thresholds cannot be met, but the exact risk over the rest of
  the window is no higher than with the gains flying now, and the loop is stable;
* ``none``: neither; such a set is never flown.

A step whose nominal flight is off the map has ``r_k = 0``; the threshold is floored at
:data:`THRESHOLD_FLOOR` times the largest threshold, so where the normal flight is off the map
the hazard flight may carry at most a thousandth of the peak step risk (a figure every result
states).  Exactly zero would ask the reach set to stay wholly off the map near its edge, a
constraint with no slope to follow where the set touches it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np

from prreach_gcs.engine.dynamics import (
    N_INPUTS,
    N_STATES,
    LinearModel,
    is_stable,
    spectral_radius,
)
from prreach_gcs.engine.errors import check_matrix
from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.engine.polygon import PolygonIntegrand
from prreach_gcs.engine.reach import Conops, Footprints, footprints, reach_operators
from prreach_gcs.engine.risk import polygon_batch, step_risk, total_risk

__all__ = [
    "ROUNDING",
    "THRESHOLD_FLOOR",
    "Claim",
    "GainCheck",
    "GainEvaluation",
    "check_gains",
    "evaluate_gain",
    "exact_thresholds",
    "footprint_box",
    "in_domain",
    "nominal_thresholds",
    "with_exact_risk",
]

# A step risk "holds" when p_k <= r_k + ROUNDING * scale.  Thresholds and risks come from
# different computations (nominal LQR, the flown gains), so a step whose risk cannot change
# (a footprint inside one uniform map cell) meets its threshold with equality only up to
# rounding; 1e-9 of the thresholds' scale is rounding, not slack.
ROUNDING = 1e-9
# Floor of a threshold, relative to the largest one (see the module docstring).
THRESHOLD_FLOOR = 1e-3


class Claim(StrEnum):
    """What a gain set is shown to do on the exact map (see the module docstring)."""

    MEETS_THRESHOLDS = "meets_thresholds"
    IMPROVES_ON_CURRENT = "improves_on_current"
    NONE = "none"


@dataclass
class GainEvaluation:
    """Risk of a gain matrix on a CONOPS, with the optimiser's integrand and the exact map."""

    K: np.ndarray
    step_risk: np.ndarray
    step_risk_exact: np.ndarray | None
    risk: float
    risk_exact: float | None
    final_distance: float
    spectral_radius: float
    footprints: Footprints = field(repr=False)

    @property
    def exact_steps(self) -> np.ndarray:
        """The exact step risks; an evaluation made without the map has none."""
        if self.step_risk_exact is None:
            raise ValueError("this evaluation was made without the exact map")
        return self.step_risk_exact

    def to_dict(self) -> dict[str, Any]:
        return {
            "step_risk": self.step_risk.tolist(),
            "step_risk_exact": None
            if self.step_risk_exact is None
            else self.step_risk_exact.tolist(),
            "risk": self.risk,
            "risk_exact": self.risk_exact,
            "final_distance": self.final_distance,
            "spectral_radius": self.spectral_radius,
        }


def evaluate_gain(
    model: LinearModel,
    conops: Conops,
    K: np.ndarray,
    integrand: PolygonIntegrand,
    hazard_map: HazardMap | None = None,
) -> GainEvaluation:
    """Step risks, total risk and final distance to target of ``u = -K x`` on ``conops``.

    ``integrand`` is what the optimiser uses (surrogate or exact grid); with ``hazard_map``
    the exact map's risks are added beside its.
    """
    K = check_matrix("gain matrix K", K, (N_INPUTS, N_STATES))
    D = model.A - model.B @ K
    fp = footprints(reach_operators(D, model.Bw, conops), conops)
    p = step_risk(fp, integrand)
    evaluation = GainEvaluation(
        K=K,
        step_risk=p,
        step_risk_exact=None,
        risk=total_risk(p),
        risk_exact=None,
        final_distance=float(np.linalg.norm(fp.centers[-1] - conops.target_xy)),
        spectral_radius=spectral_radius(D),
        footprints=fp,
    )
    return evaluation if hazard_map is None else with_exact_risk(evaluation, hazard_map, integrand)


def with_exact_risk(
    evaluation: GainEvaluation,
    hazard_map: HazardMap,
    integrand: PolygonIntegrand | None = None,
) -> GainEvaluation:
    """The same evaluation with the exact step risks filled in; ``integrand`` is what its
    step risks were computed with: when that is the map itself they are the exact ones."""
    if integrand is hazard_map:
        p_exact = evaluation.step_risk
    else:
        p_exact = step_risk(evaluation.footprints, hazard_map)
    return replace(evaluation, step_risk_exact=p_exact, risk_exact=total_risk(p_exact))


def in_domain(prints: Footprints, integrand: PolygonIntegrand) -> bool:
    """Whether every footprint lies inside the integrand's ``domain`` (if it declares one).

    A polynomial surrogate means something only where it was fitted: beyond, the cubic can go
    negative, and an optimiser that pushes the footprints there "meets" every threshold.  A
    zonotope lies in a box exactly when its interval hull does.
    """
    domain = getattr(integrand, "domain", None)
    if domain is None:
        return True
    reach = np.abs(prints.generators).sum(axis=2)  # (T + 1, 2) half-widths of the hulls
    low, high = prints.centers - reach, prints.centers + reach
    xmin, xmax, ymin, ymax = domain
    return bool(
        np.all(low[:, 0] >= xmin)
        and np.all(high[:, 0] <= xmax)
        and np.all(low[:, 1] >= ymin)
        and np.all(high[:, 1] <= ymax)
    )


def footprint_box(prints: Sequence[Footprints], margin: float) -> Bounds:
    """Bounding box of the footprints' vertices, grown by ``margin`` of its larger side.

    A surrogate must be fitted over a domain that covers the footprints it will integrate; the
    margin leaves room for the optimiser to move them.
    """
    points = np.vstack(
        [polygon_batch(fp.centers, fp.generators).vertices.reshape(-1, 2) for fp in prints]
    )
    low, high = points.min(axis=0), points.max(axis=0)
    pad = margin * float((high - low).max())
    return (
        float(low[0] - pad),
        float(high[0] + pad),
        float(low[1] - pad),
        float(high[1] + pad),
    )


def nominal_thresholds(
    nominal_model: LinearModel,
    conops: Conops,
    K_nominal: np.ndarray,
    integrand: PolygonIntegrand,
) -> np.ndarray:
    """The paper's ``r_k``: step risks of the nominal LQR with no hazard (and no wind)."""
    return evaluate_gain(nominal_model, conops.calm(), K_nominal, integrand).step_risk


def exact_thresholds(
    nominal_model: LinearModel, conops: Conops, K_nominal: np.ndarray, hazard_map: HazardMap
) -> np.ndarray:
    """:func:`nominal_thresholds` on the exact map, floored (see :data:`THRESHOLD_FLOOR`)."""
    r = nominal_thresholds(nominal_model, conops, K_nominal, hazard_map)
    return np.maximum(r, THRESHOLD_FLOOR * float(np.max(r, initial=0.0)))


@dataclass(frozen=True)
class GainCheck:
    """A gain set judged on the exact map against thresholds and against the current gains."""

    claim: Claim
    worst_step: int  # index of the step with the smallest exact margin
    worst_excess: float  # max_k (p_k - r_k), exact; <= tolerance when the thresholds hold
    tolerance: float
    stable: bool  # spectral radius within its bound (radius_bound)
    radius_bound: float
    risk_exact: float  # over the steps judged
    risk_exact_current: float | None  # the same with the gains flying now

    @property
    def meets_thresholds(self) -> bool:
        return self.claim is Claim.MEETS_THRESHOLDS


def check_gains(
    step_risk_exact: np.ndarray,
    thresholds: np.ndarray,
    radius: float,
    bound: float,
    *,
    current_step_risk_exact: np.ndarray | None = None,
    first_step: int = 0,
) -> GainCheck:
    """The claim that exact step risks ``p`` support, judged from ``first_step`` on.

    ``meets_thresholds`` when every ``p_k <= r_k`` (to rounding of the thresholds' scale) and
    the loop is stable (spectral ``radius`` within ``bound``, from
    :func:`~prreach_gcs.engine.dynamics.radius_bound`); else ``improves_on_current`` when the
    total risk is no higher than with the current gains' risks ``current_step_risk_exact``,
    and stable; else ``none``.
    """
    p = np.asarray(step_risk_exact)[first_step:]
    r = np.asarray(thresholds)[first_step:]
    scale = max(float(np.max(np.abs(r), initial=0.0)), 1e-12)
    tolerance = ROUNDING * scale
    excess = p - r
    worst = int(np.argmax(excess))
    stable = is_stable(radius, bound)
    current_risk = None
    claim = Claim.NONE
    if stable and excess[worst] <= tolerance:
        claim = Claim.MEETS_THRESHOLDS
    if current_step_risk_exact is not None:
        current_risk = total_risk(np.asarray(current_step_risk_exact)[first_step:])
        if stable and claim is Claim.NONE and total_risk(p) <= current_risk + tolerance:
            claim = Claim.IMPROVES_ON_CURRENT
    return GainCheck(
        claim=claim,
        worst_step=first_step + worst,
        worst_excess=float(excess[worst]),
        tolerance=tolerance,
        stable=stable,
        radius_bound=bound,
        risk_exact=total_risk(p),
        risk_exact_current=current_risk,
    )

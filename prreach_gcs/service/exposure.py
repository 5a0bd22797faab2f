"""One cause's exact step risks along a mission's windows, streamed a batch at a time.

For gains ``K`` and a map, every window's footprints are the same shapes (they depend on the
window's length only) shifted along its reference.  So a pass computes the reach operators and
the footprint generators once per gains, at the longest window (a shorter window's are their
first steps), merges parallel generators once per risk step
(:func:`prreach_gcs.engine.coalesce.coalesce_steps`), and then integrates the map exactly over
batches of :data:`~prreach_gcs.service.windows.BATCH_WINDOWS` windows of one length.  Each batch
is reduced at once to a few numbers per window (:class:`WindowTotals`), so memory does not grow
with the per-step values of a long mission.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cache, cached_property, lru_cache
from typing import TYPE_CHECKING

import numpy as np

from prreach_gcs.engine.cause_models import (
    CauseModel,
    HazardModelName,
    cause_model,
    reference_gain,
    rotor_headroom_n,
)
from prreach_gcs.engine.coalesce import coalesce_steps
from prreach_gcs.engine.dynamics import Cause, LinearModel, discrete_model, lqr_gain
from prreach_gcs.engine.hazard import Bounds, HazardMap, OffMapDensity
from prreach_gcs.engine.problem import position_box
from prreach_gcs.engine.reach import (
    Conops,
    Footprints,
    ReachOperators,
    footprint_centers,
    footprints,
    reach_operators,
)
from prreach_gcs.engine.risk import polygon_batch, shifted_step_risk
from prreach_gcs.mission.legs import Leg
from prreach_gcs.service.assessment_config import AssessmentConfig
from prreach_gcs.service.contributors import AREA_SIZE_M
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.windows import Window, WindowPlan

if TYPE_CHECKING:
    from prreach_gcs.engine.pipeline import PrrCase

__all__ = [
    "EXPOSURE_CACHE",
    "CauseCase",
    "FootprintSink",
    "WindowTotals",
    "check_windows",
    "mission_cause_model",
    "standard_model",
    "with_off_map_density",
]

EXPOSURE_CACHE = 16  # gain sets x maps whose totals a CauseCase keeps
# Fed a batch's footprints by a pass: (window indices, vertices (w, T + 1, 2 g, 2), gaps (T + 1,)).
FootprintSink = Callable[[np.ndarray, np.ndarray, np.ndarray], None]
# Cause models a process keeps: a flight asks for one per measured wind (its solves and
# risk-to-go), so the cache is bounded.
CAUSE_MODELS_KEPT = 64


@cache
def standard_model(cause: Cause) -> tuple[LinearModel, np.ndarray]:
    """The cause's model and its LQR gains, once per process (a warm service assesses many
    missions, and each model and DARE solve costs milliseconds); the gains are read-only."""
    model = discrete_model(cause)
    K = lqr_gain(model)
    K.setflags(write=False)
    return model, K


@lru_cache(maxsize=CAUSE_MODELS_KEPT)
def mission_cause_model(
    cause: Cause,
    hazard_model: HazardModelName,
    wind_m_s: tuple[float, float],
    altitude_m: float,
    position_uncertainty_m: float,
    horizon: int,
    period_steps: int,
) -> tuple[CauseModel, np.ndarray]:
    """The cause under ``hazard_model`` and its reference gains, once per process and
    assumptions: the one definition of a mission's cause model, which the assessment and the
    in-flight solves share.  The ``uniform`` model's matrices and gains are
    :func:`standard_model`'s; a ``city`` cause's gains are its LQR kept within the rotors'
    limits over a window of ``horizon`` x ``period_steps`` (:func:`reference_gain`)."""
    if hazard_model == "uniform":
        model, K = standard_model(cause)
        uniform = cause_model(cause, "uniform", wind_m_s=wind_m_s,
                              position_uncertainty_m=position_uncertainty_m)  # fmt: skip
        return replace(uniform, model=model), K
    K_nominal = standard_model(Cause.NONE)[1]
    built = cause_model(
        cause, hazard_model, wind_m_s=wind_m_s, altitude_m=altitude_m,
        position_uncertainty_m=position_uncertainty_m, K_nominal=K_nominal,
    )  # fmt: skip
    K = reference_gain(built, horizon, period_steps)
    K.setflags(write=False)
    return built, K


def mission_altitude_m(legs: Sequence[Leg]) -> float:
    """The highest the mission flies above its take-off point (its cruise), for the gusts:
    the gust model wants the height above ground, and NED z is relative to the map's frame."""
    if not legs:
        return 0.0
    ground = float(legs[0].start_ned_m[2])
    return max(ground - float(leg.end_ned_m[2]) for leg in legs)


def with_off_map_density(maps: Mapping[str, HazardMap]) -> dict[str, OffMapDensity]:
    """Each map with the area beyond its data scored at its largest density (not zero)."""
    return {o: m if isinstance(m, OffMapDensity) else OffMapDensity(m) for o, m in maps.items()}


@dataclass
class WindowTotals:
    """Per window, reductions of its exact step values ``p_k`` with some gains on one map.

    ``areas`` sums the terms ``-log(1 - q p_k)`` per :data:`AREA_SIZE_M` square of the steps'
    reference positions (the contributors' map areas).
    """

    survival: np.ndarray  # prod_k (1 - q p_k)
    neg_log: np.ndarray  # sum_k -log(1 - q p_k)
    p_sum: np.ndarray  # sum_k p_k
    areas: dict[tuple[int, int], float] = field(default_factory=dict)

    @classmethod
    def empty(cls, n_windows: int) -> WindowTotals:
        return cls(np.ones(n_windows), np.zeros(n_windows), np.zeros(n_windows))

    def add(self, indices: np.ndarray, references: np.ndarray, p: np.ndarray, q: float) -> None:
        """Reduce one batch: windows ``indices``, their references and step values ``p``."""
        self.survival[indices] = np.prod(1.0 - q * p, axis=1)
        terms = -np.log1p(-q * p)
        self.neg_log[indices] = terms.sum(axis=1)
        self.p_sum[indices] = p.sum(axis=1)
        cells = np.floor(references[:, 1:] / AREA_SIZE_M).astype(np.int64).reshape(-1, 2)
        # One int64 per square (north in the high, east in the low 32 bits): a 1-D unique.
        codes, inverse = np.unique((cells[:, 0] << 32) + cells[:, 1], return_inverse=True)
        sums = np.bincount(inverse.ravel(), weights=terms.ravel(), minlength=len(codes))
        east = (codes + 2**31) % 2**32 - 2**31
        north = (codes - east) >> 32
        for n, e, value in zip(north.tolist(), east.tolist(), sums.tolist(), strict=True):
            self.areas[n, e] = self.areas.get((n, e), 0.0) + value


class CauseCase:
    """One cause's model and windows, with reach operators and totals cached per gains."""

    def __init__(
        self,
        cause: Cause,
        legs: Sequence[Leg],
        config: AssessmentConfig,
        model: LinearModel | None = None,
        *,
        plan: WindowPlan | None = None,
    ) -> None:
        self.cause, self.config = cause, config
        self.plan = plan or WindowPlan.build(
            legs, horizon=config.horizon, period_steps=config.period_steps,
            position_uncertainty_m=config.position_uncertainty_m,
        )  # fmt: skip
        self._standard = model is None
        self.cause_model, self._K_lqr = mission_cause_model(
            cause, config.hazard_model, tuple(config.wind_m_s),
            mission_altitude_m(legs) if config.hazard_model == "city" else 0.0,
            config.position_uncertainty_m, config.horizon, config.period_steps,
        )  # fmt: skip
        if model is not None:  # a caller's model: no cause model beyond its matrices
            self.cause_model = replace(self.cause_model, model=model, rotor_limits=None)
        self.model = self.cause_model.model
        self.disturbance = self.cause_model.disturbance
        self.initial_set = position_box(np.zeros(2), self.cause_model.onset_half_width_m)
        self._check_horizon()
        self.n_legs = len(legs)
        self.longest = int(self.plan.steps.max()) if len(self.plan) else 1
        self._operators: dict[bytes, ReachOperators] = {}
        self._shapes: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}  # generators, gaps
        self._totals: dict[tuple[bytes, int], WindowTotals] = {}
        self.merge_area_loss = 0.0  # largest relative area a generator merge lost (<= 1e-13)

    def _check_horizon(self) -> None:
        """A cause that lasts longer than a window would be restarted mid-recovery by the next
        window's onset set: refuse windows shorter than the cause's horizon."""
        horizon = self.cause_model.horizon_s
        window_s = self.plan.horizon * self.plan.period_s
        if horizon is not None and horizon > window_s + 1e-9:
            raise BadInputError(
                f"the {self.cause} cause lasts {horizon:g} s from onset "
                f"({self.config.hazard_model} hazard model), longer than a window of "
                f"{window_s:g} s: use T x N of at least {horizon:g} s"
            )

    @cached_property
    def K_lqr(self) -> np.ndarray:
        """The cause's reference gains, the solves' starting point: its LQR (under ``city``
        kept within the rotors' limits, :func:`reference_gain`); for a caller's model, its
        LQR, computed when first solved."""
        return self._K_lqr if self._standard else lqr_gain(self.model)

    def rotor_headroom_n(self, K: np.ndarray) -> float | None:
        """Least rotor-command margin to saturation with ``K`` over every window (None when
        the hazard model has no rotor limits): the longest window's, since every window starts
        from the same onset set under the same disturbance, a shorter one is its prefix, and
        the commands depend on the tracking error only, not on where the reference is."""
        limits = self.cause_model.rotor_limits
        if limits is None:
            return None
        conops = self._template(self.longest)
        return rotor_headroom_n(self.model, K, limits, conops.initial_set, conops.disturbance,
                                conops.horizon, conops.period_steps)  # fmt: skip

    @property
    def n_windows(self) -> int:
        return len(self.plan)

    def window(self, index: int) -> Window:
        return self.plan.window(index, self.disturbance, self.initial_set)

    def window_case(self, index: int, calm: CauseCase, K_nom: np.ndarray) -> PrrCase:
        """The engine's pipeline on window ``index``: this cause, thresholds from ``calm``'s
        model flying ``K_nom``."""
        from prreach_gcs.engine.pipeline import PrrCase  # SciPy's optimisers, when solving

        conops = self.window(index).conops
        return PrrCase(self.cause, self.model, calm.model, conops, self.K_lqr, K_nom)

    def _template(self, steps: int) -> Conops:
        zeros = np.zeros((steps + 1, 2))
        return Conops(self.initial_set, steps, self.plan.period_steps, zeros, zeros[-1],
                      self.disturbance)  # fmt: skip

    def _ops(self, K: np.ndarray, steps: int) -> ReachOperators:
        """Reach operators for ``steps`` risk steps: the first ones of the longest window's."""
        key = K.tobytes()
        if key not in self._operators:
            D = self.model.A - self.model.B @ K
            self._operators[key] = reach_operators(D, self.model.Bw, self._template(self.longest))
        ops = self._operators[key]
        return ReachOperators(ops.phi, ops.gamma, ops.M[: steps + 1])

    def _footprints(self, K: np.ndarray) -> Footprints:
        """The longest window's footprints about a zero reference, every generator kept."""
        return footprints(self._ops(K, self.longest), self._template(self.longest))

    def _shape(self, K: np.ndarray, steps: int) -> Footprints:
        """Generators of steps ``0..steps`` with parallel ones merged (centres unused)."""
        merged = self._merged(K)[0][: steps + 1]
        return Footprints(np.zeros((steps + 1, 2)), merged, merged.shape[-1], 0)

    def _merged(self, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The longest window's merged generators and each step's gap (engine.coalesce)."""
        key = K.tobytes()
        if key not in self._shapes:
            merged, loss, gaps = coalesce_steps(self._footprints(K).generators)
            self._shapes[key] = (merged, gaps)
            self.merge_area_loss = max(self.merge_area_loss, loss)
        return self._shapes[key]

    def stream(
        self, K: np.ndarray, hazard_map: HazardMap, footprints: FootprintSink | None = None
    ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``(window indices, references (w, T + 1, 2), exact p_k (w, T))`` batch by batch;
        each batch's footprint polygons go to ``footprints`` too, if given (the fence check
        rides along, on the same centres)."""
        for steps, indices in self.plan.batches():
            references = self.plan.references(indices, steps)
            centers = footprint_centers(self._ops(K, steps), self._template(steps), references)
            if footprints is not None:
                footprints(indices, *self._polygons(K, steps, centers))
            yield indices, references, shifted_step_risk(self._shape(K, steps), centers, hazard_map)

    def totals(
        self, K: np.ndarray, hazard_map: HazardMap, footprints: FootprintSink | None = None
    ) -> WindowTotals:
        """:class:`WindowTotals` of ``K`` on ``hazard_map``, cached (an assessment scores the
        same gains more than once, and a flight scores many online sets); computed afresh
        when ``footprints`` wants the pass's footprints (:meth:`stream`)."""
        key = (K.tobytes(), id(hazard_map))
        if key not in self._totals or footprints is not None:
            totals = WindowTotals.empty(self.n_windows)
            for indices, references, p in self.stream(K, hazard_map, footprints):
                totals.add(indices, references, p, self.config.step_crash_probability)
            self.keep(K, hazard_map, totals)
        return self._totals[key]

    def keep(self, K: np.ndarray, hazard_map: HazardMap, totals: WindowTotals) -> None:
        """Cache ``totals`` of ``K`` on ``hazard_map`` (computed by the caller's own pass)."""
        if len(self._totals) >= EXPOSURE_CACHE:  # a flight scores many online sets
            self._totals.pop(next(iter(self._totals)))
        self._totals[K.tobytes(), id(hazard_map)] = totals

    def footprint_half_widths(self, K: np.ndarray) -> np.ndarray:
        """``(T + 1, 2)``: the x and y half-extents of the longest window's footprints (a
        zonotope's extent is its centre +- the sum of its generators' magnitudes)."""
        return np.abs(self._footprints(K).generators).sum(axis=-1)

    def leaves(self, K: np.ndarray, bounds: Bounds) -> bool:
        """True when a footprint of any window reaches outside ``bounds`` (a zonotope's extent
        is its centre +- the sum of its generators' magnitudes: exact without polygons)."""
        half = self.footprint_half_widths(K)
        xmin, xmax, ymin, ymax = bounds
        for steps, indices in self.plan.batches():
            references = self.plan.references(indices, steps)
            centers = footprint_centers(self._ops(K, steps), self._template(steps), references)
            low, high = centers[:, 1:] - half[1 : steps + 1], centers[:, 1:] + half[1 : steps + 1]
            if (
                np.any(low[..., 0] < xmin) or np.any(high[..., 0] > xmax)
                or np.any(low[..., 1] < ymin) or np.any(high[..., 1] > ymax)
            ):  # fmt: skip
                return True
        return False

    def footprint_batches(
        self, K: np.ndarray
    ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``(window indices, vertices (w, T + 1, 2 g, 2), gaps (T + 1,))`` batch by batch: the
        footprint polygon of every risk step ``0..T`` of the windows with gains ``K``, and how
        far each step's merged footprint may lie inside its exact one (engine.coalesce)."""
        for steps, indices in self.plan.batches():
            references = self.plan.references(indices, steps)
            centers = footprint_centers(self._ops(K, steps), self._template(steps), references)
            yield indices, *self._polygons(K, steps, centers)

    def _polygons(
        self, K: np.ndarray, steps: int, centers: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vertices ``(w, steps + 1, 2 g, 2)`` of the merged footprints about ``centers``
        ``(w, steps + 1, 2)``, and each step's gap."""
        shape = self._shape(K, steps).generators
        tiled = np.broadcast_to(shape, (len(centers), *shape.shape)).reshape(-1, *shape.shape[1:])
        vertices = polygon_batch(centers.reshape(-1, 2), tiled).vertices
        gaps = self._merged(K)[1][: steps + 1]
        return vertices.reshape(len(centers), steps + 1, *vertices.shape[1:]), gaps

    def polygons(self, K: np.ndarray) -> list[np.ndarray]:
        """Footprint vertices halfway through and at the end of every window, in window order."""
        per_window: list[list[np.ndarray]] = [[] for _ in range(self.n_windows)]
        for indices, vertices, _ in self.footprint_batches(K):
            steps = vertices.shape[1] - 1
            for step in sorted({max(1, steps // 2), steps}):
                for index, polygon in zip(indices, vertices[:, step], strict=True):
                    per_window[index].append(polygon)
        return [vertices for window in per_window for vertices in window]

    def risk_to_go(self, K: np.ndarray, hazard_map: HazardMap, time_s: float) -> float:
        """``1 - prod (1 - q p_k)`` with gains ``K`` over the windows not yet finished at
        ``time_s`` (the current window whole: at most one window more than the rest)."""
        ahead = self.plan.end_time_s > time_s + 1e-6
        if not ahead.any():  # a window ending now is done
            return 0.0
        return 1.0 - float(np.prod(self.totals(K, hazard_map).survival[ahead]))

    def leg_risks(self, totals: WindowTotals) -> np.ndarray:
        """Per-leg risk ``1 - prod (1 - q p_k)`` over the leg's windows, in window order."""
        survive = np.ones(self.n_legs)
        for leg, survival in zip(self.plan.leg.tolist(), totals.survival.tolist(), strict=True):
            survive[leg] *= survival
        return 1.0 - survive


def check_windows(
    flown: Sequence[tuple[CauseCase, np.ndarray]],
    calm: CauseCase,
    K_calm: np.ndarray,
    hazard_map: HazardMap,
) -> list[float]:
    """Per ``(case, K)``: the fraction of windows where every step with ``K`` is no riskier
    than ``calm``'s with ``K_calm``, in one pass over the windows (the cases share them);
    each case keeps its totals of ``K`` from the same pass."""
    q = calm.config.step_crash_probability
    totals = [WindowTotals.empty(case.n_windows) for case, _ in flown]
    counts = [0] * len(flown)
    streams = [case.stream(K, hazard_map) for case, K in flown]
    for (_, _, calm_p), *batches in zip(calm.stream(K_calm, hazard_map), *streams, strict=True):
        for index, (indices, references, p) in enumerate(batches):
            totals[index].add(indices, references, p, q)
            counts[index] += int(np.all(p <= calm_p + 1e-12, axis=1).sum())
    for (case, K), kept in zip(flown, totals, strict=True):
        case.keep(K, hazard_map, kept)
    return [count / max(1, calm.n_windows) for count in counts]

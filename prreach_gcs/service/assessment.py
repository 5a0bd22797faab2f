"""Pre-flight risk assessment of a mission, and its PRR-offline gain sets.

For every hazard cause ``c`` the vehicle is assumed to fly the nominal LQR gains ``K_nom``
under the cause's dynamics (what it flies until the service uploads new gains).  Along the
mission's windows (:mod:`prreach_gcs.service.windows`) the engine gives, for every outcome
``theta`` and risk step ``k``, the paper's ``p_theta(Z(k))``: the probability of the outcome
*if the vehicle comes down at step k*, uniformly over the reach set's footprint.

The paper multiplies those directly, which over a city makes any mission's risk ~1 (mean
person lambda over Center City is ~0.07, and a mission has hundreds of risk steps).  We weight
each step by the probability that control is lost in it, ``q = 1 - exp(-rate * period)``,
the standard ground-risk construction (P(outcome) = P(loss of control) x P(outcome | crash
location), as in JARUS SORA's ground-risk model).  ``q`` is the same at every step, so the
constraints the PRR optimiser enforces (``p_k <= r_k``) are unchanged; only the reported
probabilities become per-flight figures:

    rho_c = prod_k (1 - q sum_theta p_theta,k),   success = prod_c rho_c,   risk = 1 - success.

The verdict compares ``risk`` with the configured threshold.  With gain sets solved, each cause
is scored with its PRR-offline gains for the primary outcome when those are verified (the
service uploads them on detection; the nominal gains fly only for the detection and upload
latency, well under a second), otherwise with the nominal gains.  Both figures are reported.

The parts: :mod:`~prreach_gcs.service.assessment_config` (the assumptions and their limits),
:mod:`~prreach_gcs.service.windows` (the windows), :mod:`~prreach_gcs.service.exposure` (exact
step risks per cause, streamed), :mod:`~prreach_gcs.service.contributors` and
:mod:`~prreach_gcs.service.assessment_result` (the result); this module runs them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from prreach_gcs.domain import HAZARD_CAUSES
from prreach_gcs.engine.blas import single_threaded_blas
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.errors import EngineError
from prreach_gcs.engine.evaluation import Claim
from prreach_gcs.engine.hazard import HazardMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link.fence import FenceZone
from prreach_gcs.mission import Mission, mission_legs
from prreach_gcs.service.assessment_config import OFF_MAP_REASON, AssessmentConfig
from prreach_gcs.service.assessment_result import LegRisk, MissionAssessment, OfflineGainSet
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.exposure import (
    CauseCase,
    WindowTotals,
    check_windows,
    standard_model,
    with_off_map_density,
)
from prreach_gcs.service.fence_check import FenceWatch, record_breaches
from prreach_gcs.service.windows import WindowPlan

if TYPE_CHECKING:
    from prreach_gcs.engine.pipeline import PrrResult

__all__ = [
    "HAZARD_CAUSES",
    "OFF_MAP_REASON",
    "AssessmentConfig",
    "CauseCase",
    "LegRisk",
    "MissionAssessment",
    "OfflineGainSet",
    "assess_mission",
    "with_off_map_density",
]

FIT_RESOLUTION = 120  # samples per side of a window's surrogate fit


def assess_mission(
    mission: Mission,
    maps: Mapping[str, HazardMap],
    frame: LocalFrame,
    *,
    config: AssessmentConfig | None = None,
    map_name: str = "map",
    fence: Sequence[FenceZone] = (),
) -> MissionAssessment:
    """Assess ``mission`` over hazard ``maps`` (one per outcome) given in ``frame``; with
    the vehicle's geofence ``fence``, check the reach sets against it too
    (:mod:`~prreach_gcs.service.fence_check`, on the first outcome's pass with the nominal
    gains: no second pass over the footprints).

    Raises
    ------
    MissionError
        When the mission cannot be expanded into legs.
    EngineError
        When the reach sets are degenerate for the configured uncertainty.
    """
    # One BLAS thread throughout, not only in the solves: OpenBLAS's threads change the sums'
    # order, and the solves amplify that (risk 3.28405e-4 with 2 threads, 3.28486e-4 with 1,
    # on center_city_east_short_hop.plan), so a Dask worker (one thread) and the CLI
    # would disagree.
    with single_threaded_blas():
        return _assess_mission(mission, maps, frame, config or AssessmentConfig(), map_name, fence)


def _assess_mission(
    mission: Mission,
    maps: Mapping[str, HazardMap],
    frame: LocalFrame,
    config: AssessmentConfig,
    map_name: str,
    fence: Sequence[FenceZone],
) -> MissionAssessment:
    if config.primary_outcome not in maps:
        raise BadInputError(
            f"primary outcome {str(config.primary_outcome)!r} has no map (have {', '.join(maps)})"
        )
    legs = list(mission_legs(mission, frame))
    if not legs:
        raise BadInputError("the mission has no leg to assess (no item moves the vehicle)")
    maps = with_off_map_density(maps)
    plan = WindowPlan.build(
        legs, horizon=config.horizon, period_steps=config.period_steps,
        position_uncertainty_m=config.position_uncertainty_m,
    )  # fmt: skip
    nominal, K_nom = standard_model(Cause.NONE)
    cases = {cause: CauseCase(cause, legs, config, plan=plan) for cause in config.causes}
    off_map = any(case.leaves(K_nom, m.bounds) for case in cases.values() for m in maps.values())
    leg_risks: dict[str, dict[Cause, dict[str, np.ndarray]]] = {"nominal": {}}
    gain_sets: list[OfflineGainSet] = []
    calm = CauseCase(Cause.NONE, legs, config, nominal, plan=plan)
    scored: dict[Cause, dict[str, WindowTotals]] = {}
    watch = FenceWatch(fence, frame) if fence else None
    first = next(iter(maps))  # its pass with the nominal gains carries the fence check
    for cause, case in cases.items():
        sink = None if watch is None else watch.sink(case)
        scored[cause] = {
            o: case.totals(K_nom, m, sink if o == first else None) for o, m in maps.items()
        }
        leg_risks["nominal"][cause] = {o: case.leg_risks(t) for o, t in scored[cause].items()}
    if config.solve_gains:
        gain_sets = _gain_sets(cases, calm, K_nom, maps, scored, config)
        leg_risks["prr"] = {}
        for cause, case in cases.items():
            K = _flown_gains(case, gain_sets)
            if K is not None:
                scored[cause] = {o: case.totals(K, m) for o, m in maps.items()}
            leg_risks["prr"][cause] = {o: case.leg_risks(t) for o, t in scored[cause].items()}
    assessment = MissionAssessment(
        config=config,
        mission_sha256=mission.digest(),
        map_name=map_name,
        legs=legs,
        windows=len(plan),
        leg_risks=leg_risks,
        gain_sets=gain_sets,
        reason=OFF_MAP_REASON if off_map else None,
        off_map_density={o: m.outside_value for o, m in maps.items()},
        plan=plan,
        totals=scored,
        frame=frame,
        cases=cases,
        K_nominal=K_nom,
        merge_area_loss=max([c.merge_area_loss for c in (*cases.values(), calm)]),
    )
    if watch is not None:
        record_breaches(assessment, watch.breaches())
    return assessment


def _gain_sets(
    cases: Mapping[Cause, CauseCase],
    calm: CauseCase,
    K_nom: np.ndarray,
    maps: Mapping[str, HazardMap],
    nominal: Mapping[Cause, Mapping[str, WindowTotals]],
    config: AssessmentConfig,
) -> list[OfflineGainSet]:
    """PRR-offline for every cause and outcome on its riskiest window, re-checked exactly on
    every window: per outcome, one pass over the windows checks every cause's gains against
    the hazard-free flight's (cause by cause, then outcome, in the result)."""
    out: dict[tuple[Cause, str], OfflineGainSet] = {}
    for outcome, hazard_map in maps.items():
        solved = {}
        for cause, case in cases.items():
            worst = int(np.argmax(nominal[cause][outcome].p_sum))
            try:
                solved[cause] = (worst, _solve_window(case, calm, K_nom, hazard_map, worst, config))
            except EngineError as error:
                risk = _risk(case, nominal[cause][outcome])
                out[cause, outcome] = OfflineGainSet(
                    cause, outcome, case.K_lqr, Claim.NONE, worst, 0.0, f"solve failed: {error}",
                    risk, risk, 0.0,
                )  # fmt: skip
        flown = [(cases[cause], solution.K) for cause, (_, solution) in solved.items()]
        within = check_windows(flown, calm, K_nom, hazard_map)
        for (cause, (worst, solution)), fraction in zip(solved.items(), within, strict=True):
            case = cases[cause]
            headroom = case.rotor_headroom_n(solution.K)
            message = solution.explain()
            if headroom is not None and headroom < 0:
                message += (f"; a rotor saturates ({headroom:.3g} N of headroom): the linear "
                            "reach set is not the flight's, so not verified")  # fmt: skip
            out[cause, outcome] = OfflineGainSet(
                cause=cause,
                outcome=outcome,
                K=solution.K,
                claim=solution.claim,
                window=worst,
                solve_time_s=solution.solve_time_s,
                message=message,
                risk_nominal_gains=_risk(case, nominal[cause][outcome]),
                risk=_risk(case, case.totals(solution.K, hazard_map)),
                windows_within_nominal=fraction,
                rotor_headroom_n=headroom,
            )
    return [out[cause, outcome] for cause in cases for outcome in maps]


def _risk(case: CauseCase, totals: WindowTotals) -> float:
    """The mission's risk of one cause and outcome: ``1 - prod over legs (1 - leg risk)``."""
    return float(1 - np.prod(1 - case.leg_risks(totals)))


def _solve_window(
    case: CauseCase,
    calm: CauseCase,
    K_nom: np.ndarray,
    hazard_map: HazardMap,
    window: int,
    config: AssessmentConfig,
) -> PrrResult:
    """The pipeline on window ``window``; the gains flying meanwhile are the nominal ones."""
    from prreach_gcs.engine.pipeline import FitSettings  # SciPy's optimisers, when solving

    fit = FitSettings(degree=config.surrogate_degree, resolution=FIT_RESOLUTION)
    # SLSQP may try unstable gains on its way; their reach sets overflow before the iterate
    # is rejected, which is expected and reported through the solution instead.
    with np.errstate(over="ignore", invalid="ignore"):
        return case.window_case(window, calm, K_nom).solve(hazard_map, fit=fit, K_current=K_nom)


def _flown_gains(case: CauseCase, gain_sets: Sequence[OfflineGainSet]) -> np.ndarray | None:
    """The primary outcome's verified gain set for the cause, or None (nominal gains fly)."""
    return next(
        (
            g.K
            for g in gain_sets
            if g.cause is case.cause and g.outcome == case.config.primary_outcome and g.verified
        ),
        None,
    )

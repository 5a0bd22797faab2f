"""PRR-online for the rest of the flight: the solve the service runs when a cause appears.

An :class:`OnlinePlanner` is built once per mission (legs, models, LQR gains, the verified
PRR-offline sets).  :meth:`OnlinePlanner.solve` then takes the cause, where the vehicle is (its
NED position, or the mission time) and the measured wind, and solves on the next ``horizon``
risk steps of the remaining reference, from the vehicle's state set: its tracking error,
widened by the position uncertainty.  The thresholds are the nominal LQR's step risks from that
same set ("no riskier from here on than a normal flight"), as in the paper's PRR-online.

The rest of the flight enters through the gains the solve stays closest to: the cause's
verified offline set, solved on the mission's riskiest window and checked on every window,
rather than the cause's LQR (the paper's reference).  Where that set already bounds the
current window the solve returns it unchanged; otherwise it is changed as little as the window
requires.  :meth:`OnlinePlanner.risk_to_go` scores any gains over the rest of the flight.
Nothing here blocks or sleeps: the service runs it in a worker.

A solve is split so that it can run in another process: :meth:`OnlinePlanner.request` is the
mission's part (the CONOPS from the onset state, the cause's model and reference gains under the
mission's hazard model: a few hundred floats), and :class:`OnlineSolver` holds what is the same
for every mission (the maps, the nominal model and LQR).  The cause's model is the one its
assessment scored (:func:`~prreach_gcs.service.exposure.mission_cause_model`, through the
planner's :class:`~prreach_gcs.service.exposure.CauseCase`): under ``city`` it depends on the
mission's altitude and wind, so it travels with the request rather than living in a worker.
Under ``city`` a solution whose rotor commands leave ``[0, T_max]`` over the window carries no
claim (its linear reach set is not the flight's) and is not flown.  The service's worker
processes build their solver once, at start (:func:`install_solver`), and
:func:`solve_in_worker` answers a request with it.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from concurrent.futures import Executor, Future
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from prreach_gcs.engine.cause_models import CauseModel, mean_wind_at_m_s, rotor_headroom_n
from prreach_gcs.engine.dynamics import N_STATES, Cause
from prreach_gcs.engine.evaluation import Claim
from prreach_gcs.engine.hazard import HazardMap
from prreach_gcs.engine.pipeline import FitSettings, PrrCase, PrrResult
from prreach_gcs.engine.problem import state_set
from prreach_gcs.engine.reach import Conops
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Mission, mission_legs
from prreach_gcs.service.assessment import AssessmentConfig, CauseCase, with_off_map_density
from prreach_gcs.service.exposure import mission_altitude_m, standard_model

__all__ = [
    "ONLINE_FIT_RESOLUTION",
    "OnlinePlanner",
    "OnlineRequest",
    "OnlineSolution",
    "OnlineSolver",
    "install_solver",
    "solve_in_worker",
    "worker_solver",
]

# Samples per side of the online surrogate fit: a window's domain spans a few map cells, and
# the least squares over 60 x 60 samples takes ~20 ms instead of ~100 ms for 120 x 120.
ONLINE_FIT_RESOLUTION = 60


@dataclass
class OnlineSolution:
    cause: Cause
    outcome: str
    mission_time_s: float
    solution: PrrResult
    rotor_headroom_n: float | None = None  # least rotor margin over the window (city)

    @property
    def K(self) -> np.ndarray:
        return self.solution.K

    @property
    def saturates(self) -> bool:
        return self.rotor_headroom_n is not None and self.rotor_headroom_n < 0

    @property
    def claim(self) -> Claim:
        return Claim.NONE if self.saturates else self.solution.claim

    @property
    def verified(self) -> bool:
        return self.solution.verified and not self.saturates

    def explain(self) -> str:
        if not self.saturates:
            return self.solution.explain()
        return (f"{self.solution.explain()}; a rotor saturates ({self.rotor_headroom_n:.3g} N "
                "of headroom): the linear reach set is not the flight's")  # fmt: skip


@dataclass(frozen=True)
class OnlineRequest:
    """One online solve, as shipped to a worker: the onset state, the cause's model under the
    mission's hazard model, and the gains around it."""

    cause: Cause
    outcome: str
    mission_time_s: float
    conops: Conops
    cause_model: CauseModel  # the mission's (the assessment's) model of the cause
    K_lqr: np.ndarray  # the cause's reference LQR under that model
    K_reference: np.ndarray  # what the solve starts from and stays close to
    K_current: np.ndarray | None  # what would fly without it (the improves_on_current yardstick)
    # The solver's anytime budget: ``budget_share`` of what is left until ``deadline_s`` (on
    # ``time.monotonic``, one clock for every process of the machine) when the solve starts,
    # so time spent queued or shipped is not the solver's.  ``None``: no budget.
    deadline_s: float | None = None
    budget_share: float = 1.0

    def time_budget_s(self, now_s: float) -> float | None:
        if self.deadline_s is None:
            return None
        return self.budget_share * max(0.0, self.deadline_s - now_s)


class OnlineSolver:
    """What every online solve needs whatever the mission: maps, the nominal model and LQR
    (the thresholds' flight); the cause's model comes with each request."""

    def __init__(self, maps: Mapping[str, HazardMap], config: AssessmentConfig) -> None:
        self.config = config
        self.maps = with_off_map_density(maps)  # scored as the assessment scores them
        self.nominal, self.K_nom = standard_model(Cause.NONE)
        self.fit = FitSettings(degree=config.surrogate_degree, resolution=ONLINE_FIT_RESOLUTION)

    def solve(self, request: OnlineRequest) -> OnlineSolution:
        """PRR-online for ``request`` through the engine's pipeline, on its anytime budget."""
        case = PrrCase(
            request.cause,
            request.cause_model.model,
            self.nominal,
            request.conops,
            request.K_lqr,
            self.K_nom,
            K_reference=request.K_reference,
        )
        budget = request.time_budget_s(time.monotonic())
        with np.errstate(over="ignore", invalid="ignore"):  # see assessment._offline_gains
            solution = case.solve(
                self.maps[request.outcome],
                fit=self.fit,
                K_current=request.K_current,
                time_budget_s=budget,
            )
        return OnlineSolution(request.cause, request.outcome, request.mission_time_s, solution,
                              _headroom(request, solution.K))  # fmt: skip


def _headroom(request: OnlineRequest, K: np.ndarray) -> float | None:
    """The least rotor margin of ``K`` over the request's window (None: no rotor limits)."""
    limits, conops = request.cause_model.rotor_limits, request.conops
    if limits is None:
        return None
    return rotor_headroom_n(request.cause_model.model, K, limits, conops.initial_set,
                            conops.disturbance, conops.horizon, conops.period_steps)  # fmt: skip


_WORKER_SOLVER: OnlineSolver | None = None  # this worker process's, from install_solver


def install_solver(maps: Mapping[str, HazardMap], config: AssessmentConfig) -> None:
    """Build this process's solver (a worker's initializer: once, before any request)."""
    global _WORKER_SOLVER
    _WORKER_SOLVER = OnlineSolver(maps, config)


def worker_solver() -> OnlineSolver:
    """The solver :func:`install_solver` built in this process."""
    if _WORKER_SOLVER is None:
        raise RuntimeError("no online solver in this process: install_solver first")
    return _WORKER_SOLVER


def solve_in_worker(request: OnlineRequest) -> OnlineSolution:
    """Answer ``request`` with this worker process's solver."""
    return worker_solver().solve(request)


class OnlinePlanner:
    """Everything about a mission that an online solve needs, computed before the flight."""

    def __init__(
        self,
        mission: Mission,
        maps: Mapping[str, HazardMap],
        frame: LocalFrame,
        *,
        config: AssessmentConfig | None = None,
        offline_sets: Mapping[Cause, np.ndarray] | None = None,
        solver: OnlineSolver | None = None,
        solves_in_workers: bool = False,
    ) -> None:
        self.config = config or AssessmentConfig()
        # The maps and the nominal model of every mission (a service shares one solver).
        self.solver = solver or OnlineSolver(maps, self.config)
        # True when the executor given to :meth:`submit` is a pool of worker processes that
        # ran :func:`install_solver` with these maps and this config.
        self.solves_in_workers = solves_in_workers
        self.maps = self.solver.maps
        self.legs = mission_legs(mission, frame)
        if not self.legs:
            raise ValueError("the mission has no leg to fly")
        self.nominal, self.K_nom = self.solver.nominal, self.solver.K_nom
        # Each cause as the mission's assessment models it (its hazard model, altitude, wind).
        self._cases = {c: CauseCase(c, self.legs, self.config) for c in self.config.causes}
        self.K_lqr = {cause: case.K_lqr for cause, case in self._cases.items()}
        # The gains each online solve stays closest to: the cause's verified PRR-offline set,
        # which was checked on every window of the mission, else the cause's reference LQR.
        self.reference_gains = self.K_lqr | dict(offline_sets or {})
        self.end_time_s = self.legs[-1].start_time_s + self.legs[-1].duration_s
        self._measured_wind: dict[tuple[float, float], CauseCase] = {}  # the latest wind only

    def risk_to_go(
        self,
        cause: Cause,
        K: np.ndarray,
        *,
        time_s: float,
        wind_ned_m_s: tuple[float, float] | None = None,
        outcome: str | None = None,
    ) -> float:
        """Risk for the rest of the flight flying ``K`` under ``cause``, on the exact map.

        As the assessment computes it (windows restarting from the position uncertainty,
        each step weighted by the chance of losing control in it), from the window the
        vehicle is in; with the measured wind for the wind cause.
        """
        hazard_map = self.maps[outcome or self.config.primary_outcome]
        return self._case(cause, wind_ned_m_s).risk_to_go(K, hazard_map, time_s)

    def _case(self, cause: Cause, wind_ned_m_s: tuple[float, float] | None) -> CauseCase:
        """The cause's windows, the wind cause's under the measured wind (built once per wind:
        a report scores two gain sets, and its reach operators are cached per case)."""
        if cause is not Cause.WIND or wind_ned_m_s is None:
            return self._cases[cause]
        wind = (float(wind_ned_m_s[0]), float(wind_ned_m_s[1]))
        if wind not in self._measured_wind:
            config = replace(self.config, wind_m_s=self._assumed_wind(wind))
            plan = self._cases[cause].plan
            self._measured_wind = {wind: CauseCase(cause, self.legs, config, plan=plan)}
        return self._measured_wind[wind]

    def _assumed_wind(self, measured: tuple[float, float]) -> tuple[float, float]:
        """The configured wind that the measured one is: itself (``uniform``), or under
        ``city`` the W20 whose mean-wind profile gives it at the mission's altitude (the
        vehicle measures the wind where it flies)."""
        if self.config.hazard_model != "city":
            return measured
        scale = mean_wind_at_m_s(1.0, mission_altitude_m(self.legs))
        return (measured[0] / scale, measured[1] / scale)

    def reference_at(self, time_s: float) -> np.ndarray:
        """Reference NED position ``time_s`` into the mission (clamped to its ends)."""
        for leg in self.legs:
            if time_s < leg.start_time_s + leg.duration_s:
                return leg.position_at(time_s - leg.start_time_s)
        return self.legs[-1].end_ned_m.copy()

    def locate(self, position_ned_m: np.ndarray, *, after_s: float = 0.0) -> float:
        """Mission time of the reference point nearest to ``position_ned_m`` (north, east, down).

        Distances are 3-D, so a climb or descent over one spot resolves by altitude; ``after_s``
        excludes the part already flown, so a route that crosses itself resolves to the pass
        the vehicle is on.
        """
        best_time, best_distance = after_s, np.inf
        point = np.asarray(position_ned_m, dtype=float)[:3]
        for leg in self.legs:
            if leg.start_time_s + leg.duration_s < after_s:
                continue
            start, velocity = leg.start_ned_m, leg.velocity_ned_m_s
            speed2 = float(velocity @ velocity)
            t = 0.0 if speed2 == 0 else float((point - start) @ velocity) / speed2
            t = min(max(t, max(0.0, after_s - leg.start_time_s)), leg.duration_s)
            distance = float(np.linalg.norm(start + velocity * t - point))
            if distance < best_distance:
                best_time, best_distance = leg.start_time_s + t, distance
        return best_time

    def conops(
        self,
        cause: Cause,
        time_s: float,
        error_state: np.ndarray | None,
        wind_ned_m_s: tuple[float, float] | None,
    ) -> Conops:
        """The next ``horizon`` risk steps of reference from ``time_s``, from the state set:
        the tracking error widened by the cause's onset box (the position uncertainty, or a
        GPS glitch's under ``city``), under the cause's disturbance (the measured wind's)."""
        config = self.config
        times = time_s + np.arange(config.horizon + 1) * config.risk_period_s
        reference = np.array([self.reference_at(t)[:2] for t in times])
        center = np.zeros(N_STATES) if error_state is None else np.asarray(error_state, float)
        modelled = self._case(cause, wind_ned_m_s).cause_model
        return Conops(
            initial_set=state_set(center, modelled.onset_half_width_m),
            horizon=config.horizon,
            period_steps=config.period_steps,
            reference_xy=reference,
            target_xy=reference[-1],
            disturbance=modelled.disturbance,
        )

    def request(
        self,
        cause: Cause,
        *,
        time_s: float,
        error_state: np.ndarray | None = None,
        wind_ned_m_s: tuple[float, float] | None = None,
        outcome: str | None = None,
        K_current: np.ndarray | None = None,
        deadline_s: float | None = None,
        budget_share: float = 1.0,
    ) -> OnlineRequest:
        """The online solve for ``cause`` from mission time ``time_s``, ready to ship.

        ``error_state`` is the 12-state tracking error ``x - x_ref`` (zero when unknown);
        ``wind_ned_m_s`` the measured wind for the wind cause.  The solve starts from, and
        stays close to, the cause's reference gains (the offline set); ``K_current`` is what
        would fly without it (default: those gains), the yardstick of ``improves_on_current``.
        ``deadline_s`` and ``budget_share`` give the solver's anytime budget
        (:meth:`OnlineRequest.time_budget_s`).
        """
        case = self._case(cause, wind_ned_m_s)
        return OnlineRequest(
            cause,
            outcome or self.config.primary_outcome,
            time_s,
            self.conops(cause, time_s, error_state, wind_ned_m_s),
            case.cause_model,
            case.K_lqr,
            self.reference_gains[cause],
            K_current,
            deadline_s,
            budget_share,
        )

    def submit(self, executor: Executor, request: OnlineRequest) -> Future[OnlineSolution]:
        """Run ``request`` on ``executor``: its worker processes' solvers, or this one's."""
        if self.solves_in_workers:
            return executor.submit(solve_in_worker, request)
        return executor.submit(self.solver.solve, request)

    def solve(
        self, cause: Cause, *, time_budget_s: float | None = None, **options: Any
    ) -> OnlineSolution:
        """PRR-online in this thread: :meth:`request` (``options``), ``time_budget_s`` from
        now."""
        deadline = None if time_budget_s is None else time.monotonic() + time_budget_s
        return self.solver.solve(self.request(cause, deadline_s=deadline, **options))

"""A mission as a chain of CONOPS windows for the engine (DESIGN section 4).

Each leg's constant-velocity reference is cut into windows of ``horizon`` risk steps of
``period_steps`` model steps each.  Every window is one engine :class:`Conops`: its states are
tracking errors about the leg's reference, and its initial set is the vehicle's state
uncertainty (a position box) at the window's start.  Restarting from the state uncertainty is
what keeps the reach sets meaningful along a long mission: the closed loop contracts any
initial set, and after a few seconds the footprint of the *tracking error* alone would be a
point; the estimator's uncertainty, however, never goes away.

A :class:`WindowPlan` holds the windows as a few numbers each (leg, first step, steps, start
time); references and :class:`Window` objects are built on demand, a batch at a time, so an
assessment's memory does not grow with the windows' reference arrays.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from prreach_gcs.domain import MODEL_DT_S
from prreach_gcs.engine.problem import position_box
from prreach_gcs.engine.reach import Conops
from prreach_gcs.engine.zonotope import Zonotope
from prreach_gcs.mission.legs import Leg
from prreach_gcs.service.errors import BadInputError

__all__ = ["BATCH_WINDOWS", "Window", "WindowPlan", "mission_windows"]

BATCH_WINDOWS = 256  # windows integrated together: bounds the memory of a pass


@dataclass(frozen=True, eq=False)
class Window:
    """One engine CONOPS along leg ``leg``, starting ``start_time_s`` into the mission."""

    leg: int
    start_time_s: float
    conops: Conops

    @property
    def risk_period_s(self) -> float:
        return self.conops.period_steps * MODEL_DT_S

    @property
    def duration_s(self) -> float:
        return self.conops.horizon * self.risk_period_s


@dataclass(frozen=True, eq=False)
class WindowPlan:
    """Windows covering every leg; the last window of a leg is shortened to end with it.

    Per window: its leg, its first risk step within the leg and its number of steps.
    """

    legs: tuple[Leg, ...]
    horizon: int
    period_steps: int
    initial_set: Zonotope
    leg: np.ndarray
    first: np.ndarray
    steps: np.ndarray

    @classmethod
    def build(
        cls,
        legs: Sequence[Leg],
        *,
        horizon: int,
        period_steps: int,
        position_uncertainty_m: float,
    ) -> WindowPlan:
        if position_uncertainty_m <= 0:
            raise BadInputError(
                f"position uncertainty must be positive (a footprint needs an area), "
                f"got {position_uncertainty_m} m"
            )
        period_s = period_steps * MODEL_DT_S
        leg_of, first_of, steps_of = [], [], []
        for leg in legs:
            steps = max(1, math.ceil(leg.duration_s / period_s - 1e-9))
            firsts = np.arange(0, steps, horizon)
            leg_of.append(np.full(len(firsts), leg.index))
            first_of.append(firsts)
            steps_of.append(np.minimum(horizon, steps - firsts))
        return cls(
            legs=tuple(legs),
            horizon=horizon,
            period_steps=period_steps,
            initial_set=position_box(np.zeros(2), position_uncertainty_m),
            leg=np.concatenate(leg_of or [np.zeros(0, int)]),
            first=np.concatenate(first_of or [np.zeros(0, int)]),
            steps=np.concatenate(steps_of or [np.zeros(0, int)]),
        )

    def __len__(self) -> int:
        return len(self.leg)

    @property
    def period_s(self) -> float:
        return self.period_steps * MODEL_DT_S

    @property
    def start_time_s(self) -> np.ndarray:
        starts = np.array([leg.start_time_s for leg in self.legs])
        return starts[self.leg] + self.first * self.period_s

    @property
    def end_time_s(self) -> np.ndarray:
        return self.start_time_s + self.steps * self.period_s

    def batches(self, size: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
        """``(steps, window indices)``: windows of one length, at most ``size`` (default
        :data:`BATCH_WINDOWS`) at a time."""
        size = size or BATCH_WINDOWS
        for steps in np.unique(self.steps):
            indices = np.flatnonzero(self.steps == steps)
            for start in range(0, len(indices), size):
                yield int(steps), indices[start : start + size]

    def references(self, indices: np.ndarray, steps: int) -> np.ndarray:
        """Reference (x, y) at risk steps ``0..steps`` of the windows ``indices`` (all of
        ``steps`` steps), ``(w, steps + 1, 2)``: each leg's position, clamped to the leg."""
        legs = self.leg[indices]
        start = np.array([leg.start_ned_m[:2] for leg in self.legs])[legs]
        velocity = np.array([leg.velocity_ned_m_s[:2] for leg in self.legs])[legs]
        duration = np.array([leg.duration_s for leg in self.legs])[legs]
        times = (self.first[indices, None] + np.arange(steps + 1)) * self.period_s
        times = np.minimum(np.maximum(times, 0.0), duration[:, None])
        return start[:, None, :] + velocity[:, None, :] * times[..., None]

    def window(
        self,
        index: int,
        disturbance: Zonotope | None = None,
        initial_set: Zonotope | None = None,
    ) -> Window:
        """Window ``index`` as an engine CONOPS; ``initial_set``: a cause's own onset set
        (default: the plan's position box)."""
        steps = int(self.steps[index])
        reference = self.references(np.array([index]), steps)[0]
        conops = Conops(
            initial_set=self.initial_set if initial_set is None else initial_set,
            horizon=steps,
            period_steps=self.period_steps,
            reference_xy=reference,
            target_xy=reference[-1],
            disturbance=disturbance,
        )
        return Window(int(self.leg[index]), float(self.start_time_s[index]), conops)


def mission_windows(
    legs: Sequence[Leg],
    *,
    horizon: int,
    period_steps: int,
    position_uncertainty_m: float,
    disturbance: Zonotope | None = None,
) -> list[Window]:
    """Every window of :class:`WindowPlan` as a :class:`Window`."""
    plan = WindowPlan.build(
        legs, horizon=horizon, period_steps=period_steps,
        position_uncertainty_m=position_uncertainty_m,
    )  # fmt: skip
    return [plan.window(i, disturbance) for i in range(len(plan))]

"""A mission as a chain of CONOPS windows for the engine (DESIGN section 4).

Each leg's constant-velocity reference is cut into windows of ``horizon`` risk steps of
``period_steps`` model steps each.  Every window is one engine :class:`Conops`: its states are
tracking errors about the leg's reference, and its initial set is the vehicle's state
uncertainty (a position box) at the window's start.  Restarting from the state uncertainty is
what keeps the reach sets meaningful along a long mission: the closed loop contracts any
initial set, and after a few seconds the footprint of the *tracking error* alone would be a
point; the estimator's uncertainty, however, never goes away.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from prreach_gcs.domain import MODEL_DT_S
from prreach_gcs.engine.problem import position_box
from prreach_gcs.engine.reach import Conops
from prreach_gcs.engine.zonotope import Zonotope
from prreach_gcs.mission.legs import Leg
from prreach_gcs.service.errors import BadInputError

__all__ = ["Window", "mission_windows"]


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


def mission_windows(
    legs: Sequence[Leg],
    *,
    horizon: int,
    period_steps: int,
    position_uncertainty_m: float,
    disturbance: Zonotope | None = None,
) -> list[Window]:
    """Windows covering every leg; the last window of a leg is shortened to end with it."""
    if position_uncertainty_m <= 0:
        raise BadInputError(
            f"position uncertainty must be positive (a footprint needs an area), "
            f"got {position_uncertainty_m} m"
        )
    initial_set = position_box(np.zeros(2), position_uncertainty_m)
    period_s = period_steps * MODEL_DT_S
    windows = []
    for leg in legs:
        steps = max(1, math.ceil(leg.duration_s / period_s - 1e-9))
        for first in range(0, steps, horizon):
            count = min(horizon, steps - first)
            times = (first + np.arange(count + 1)) * period_s
            reference = np.array([leg.position_at(t)[:2] for t in times])
            conops = Conops(
                initial_set=initial_set,
                horizon=count,
                period_steps=period_steps,
                reference_xy=reference,
                target_xy=reference[-1],
                disturbance=disturbance,
            )
            windows.append(Window(leg.index, leg.start_time_s + times[0], conops))
    return windows

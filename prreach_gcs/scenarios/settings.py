"""The scenarios the product flies: a map, its CONOPS and the model settings solved with.

``paper``: the paper's grids and CONOPS with the engine's defaults.  ``philadelphia``: the real
Center City East maps (exact polygons) and the first of its CONOPS, in metres, with the
city-scale LQR weights, risk period, loss-of-control weighting and decay margin below.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from prreach_gcs.domain import LOSS_OF_CONTROL_PER_H, MODEL_DT_S, loss_of_control_per_step
from prreach_gcs.engine.dynamics import DEFAULT_DECAY_RATE_PER_S, LQR_Q, LQR_R
from prreach_gcs.engine.hazard import GridMap, HazardMap, PolygonMap
from prreach_gcs.engine.problem import PAPER_HORIZON, PAPER_PERIOD_STEPS
from prreach_gcs.maps import NamedMap, load_map
from prreach_gcs.scenarios.conops import PAPER_CONOPS, ConopsSpec, philadelphia_conops

__all__ = [
    "CITY_DECAY_RATE_PER_S",
    "CITY_LQR_Q",
    "CITY_PERIOD_STEPS",
    "LOSS_OF_CONTROL_PER_H",
    "Scenario",
    "loss_of_control_per_step",
    "scaled",
    "scenario",
]

# Bryson's rule at the city CONOPS's scale: acceptable excursions of 200 m in position, 10 m/s
# in velocity and 0.2 rad of tilt (other states and the inputs as engine.dynamics).  The
# engine's default (1 m, 2 m/s) regulates a 700 m error at ~480 m/s with a tilt of thousands of
# degrees in the linear model; these weights fly it at <= 22 m/s and <= 34 degrees.
CITY_LQR_Q = np.diag(
    1.0 / np.array([200.0, 200.0, 0.5, 0.2, 0.2, 0.5, 10.0, 10.0, 2.0, 2.0, 2.0, 2.0]) ** 2
)
# 240 x 10 ms = 2.4 s per risk step, 25 steps = 60 s: the nominal flight covers 90 % of the
# 690 m in 51 s, about 30 m (a quarter block) per risk step at cruise.
CITY_PERIOD_STEPS = 240
# The slowest closed-loop mode of a 700 m linear regulation decays at ~0.05 /s; the engine's
# 0.1 /s stability margin is meant for the paper's 2 s flight.  Require 0.02 /s (50 s).
CITY_DECAY_RATE_PER_S = 0.02


@dataclass(frozen=True)
class Scenario:
    """A map with its CONOPS and the model settings the experiments use on it."""

    named: NamedMap
    conops: ConopsSpec
    horizon: int
    period_steps: int
    Q: np.ndarray
    R: np.ndarray
    decay_rate_per_s: float
    degree: int = 3

    @property
    def name(self) -> str:
        return self.named.name


@dataclass(frozen=True)
class _Settings:
    """What sets a scenario apart: its CONOPS (from its map's frame) and model settings."""

    conops: Callable[[NamedMap], ConopsSpec]
    period_steps: int
    Q: np.ndarray
    decay_rate_per_s: float
    weigh_loss_of_control: bool  # lambda times the chance of losing control in a risk step


_SETTINGS = {
    "paper": _Settings(
        conops=lambda named: PAPER_CONOPS,
        period_steps=PAPER_PERIOD_STEPS,
        Q=LQR_Q,
        decay_rate_per_s=DEFAULT_DECAY_RATE_PER_S,
        weigh_loss_of_control=False,
    ),
    "philadelphia": _Settings(
        conops=lambda named: philadelphia_conops().local(named.frame),
        period_steps=CITY_PERIOD_STEPS,
        Q=CITY_LQR_Q,
        decay_rate_per_s=CITY_DECAY_RATE_PER_S,
        weigh_loss_of_control=True,
    ),
}


def scenario(name: str, *, data_dir: str | None = None, degree: int = 3) -> Scenario:
    """``paper``: the paper's grids and CONOPS with the engine's defaults; ``philadelphia``:
    the real Center City East maps (exact polygons) and its first CONOPS, in metres."""
    settings = _SETTINGS.get(name)
    if settings is None:
        raise ValueError(f"unknown reproduction map {name!r}; choose 'paper' or 'philadelphia'")
    named = load_map(name, data_dir=data_dir)
    if settings.weigh_loss_of_control:
        q = loss_of_control_per_step(settings.period_steps * MODEL_DT_S)
        named = replace(named, maps={k: scaled(m, q) for k, m in named.maps.items()})
    return Scenario(
        named=named,
        conops=settings.conops(named),
        horizon=PAPER_HORIZON,
        period_steps=settings.period_steps,
        Q=settings.Q,
        R=LQR_R,
        decay_rate_per_s=settings.decay_rate_per_s,
        degree=degree,
    )


def scaled(hazard_map: HazardMap, factor: float) -> HazardMap:
    """``factor * lambda`` as a map of the same kind."""
    if isinstance(hazard_map, GridMap):
        return GridMap(hazard_map.extent, factor * hazard_map.values)
    if isinstance(hazard_map, PolygonMap):
        return PolygonMap(hazard_map.polygons, factor * hazard_map.values)
    raise TypeError(f"cannot scale a {type(hazard_map).__name__}")

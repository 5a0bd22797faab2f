"""Where a mission's risk comes from: its top legs, windows and map areas, with their shares.

The mission's success probability is a product over risk steps, causes and outcomes,
``success = prod (1 - q p)``, so ``-log(success)`` is a *sum* of per-step terms
``-log(1 - q p)``.  Each leg, window, map area, cause or outcome gets the share of that sum
its steps carry: the shares of a partition add up to exactly 1, and ``share x risk`` is the
risk it is responsible for (to first order, which at per-flight risks of 1e-3 is exact to
0.1 %).  A step is placed on the map at its reference position (the centre of its footprint
up to the tracking error, which stays within metres of it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission.legs import Leg
from prreach_gcs.mission.model import Command
from prreach_gcs.service.windows import Window

__all__ = ["AREA_SIZE_M", "TOP_COUNT", "Contributor", "Contributors", "risk_contributors"]

AREA_SIZE_M = 100.0  # side of the map squares steps are binned into (about a city block)
TOP_COUNT = 5
Describe = Callable[[int], tuple[str, dict[str, Any]]]


@dataclass(frozen=True)
class Contributor:
    """One leg, window or map area and its share of the mission's ``-log(success)``."""

    kind: str  # "leg", "window" or "area"
    index: int  # leg index, window index, or the area's rank
    share: float
    risk: float  # share x mission risk
    label: str
    detail: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "share": self.share, "risk": self.risk,
                "label": self.label, **self.detail}  # fmt: skip


@dataclass(frozen=True)
class Contributors:
    """Top contributors of each kind, and the full split by cause and by outcome."""

    legs: list[Contributor]
    windows: list[Contributor]
    areas: list[Contributor]
    causes: dict[str, float]  # share per cause (sums to 1)
    outcomes: dict[str, float]  # share per outcome (sums to 1)
    area_size_m: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "share of -log(success probability) carried by each part's risk steps",
            "area_size_m": self.area_size_m,
            "causes": self.causes,
            "outcomes": self.outcomes,
            "legs": [c.to_dict() for c in self.legs],
            "windows": [c.to_dict() for c in self.windows],
            "areas": [c.to_dict() for c in self.areas],
        }


def risk_contributors(
    legs: Sequence[Leg],
    windows: Sequence[Window],
    exposure: Mapping[Cause, Mapping[str, Sequence[np.ndarray]]],
    step_crash_probability: float,
    *,
    frame: LocalFrame | None = None,
    top: int = TOP_COUNT,
    area_size_m: float = AREA_SIZE_M,
) -> Contributors:
    """Top ``top`` legs, windows and ``area_size_m`` map squares by share of the risk.

    ``exposure[cause][outcome][w]`` holds the exact ``p_k`` of window ``w`` (steps ``1..T``)
    with the gains the assessment scores; ``frame`` adds WGS84 positions to the areas.
    """
    q = step_crash_probability
    by_part = {
        (cause, outcome): [-np.log1p(-q * np.asarray(p)) for p in per_window]
        for cause, per_outcome in exposure.items()
        for outcome, per_window in per_outcome.items()
    }
    steps = [sum(parts[w] for parts in by_part.values()) for w in range(len(windows))]
    total = float(sum(s.sum() for s in steps))
    risk = -math.expm1(-total)

    def share(value: float) -> float:
        return float(value) / total if total > 0 else 0.0

    def top_of(kind: str, values: np.ndarray, describe: Describe) -> list[Contributor]:
        order = [int(i) for i in np.argsort(-values, kind="stable")[:top] if values[i] > 0]
        return [
            Contributor(kind, i, share(values[i]), share(values[i]) * risk, *describe(i))
            for i in order
        ]

    window_values = np.array([s.sum() for s in steps])
    leg_values = np.zeros(len(legs))
    np.add.at(leg_values, [w.leg for w in windows], window_values)
    areas, area_values = _bin_steps(windows, steps, area_size_m)
    return Contributors(
        legs=top_of("leg", leg_values, lambda i: _describe_leg(legs[i])),
        windows=top_of("window", window_values, lambda i: _describe_window(i, windows[i])),
        areas=[
            replace(area, index=rank)  # an area's index is its rank; the bin number is internal
            for rank, area in enumerate(
                top_of("area", area_values, lambda i: _describe_area(areas[i], area_size_m, frame))
            )
        ],
        causes=_split(by_part, 0, share),
        outcomes=_split(by_part, 1, share),
        area_size_m=area_size_m,
    )


def _split(
    by_part: Mapping[tuple[Cause, str], list[np.ndarray]],
    key: int,
    share: Callable[[float], float],
) -> dict[str, float]:
    out: dict[str, float] = {}
    for part, values in by_part.items():
        name = part[0].value if key == 0 else part[1]
        out[name] = out.get(name, 0.0) + share(sum(float(v.sum()) for v in values))
    return out


def _bin_steps(
    windows: Sequence[Window], steps: Sequence[np.ndarray], size_m: float
) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Sum step terms per ``size_m`` square of their reference position."""
    cells = np.vstack([np.floor(w.conops.reference_xy[1:] / size_m).astype(int) for w in windows])
    values = np.concatenate(list(steps))
    keys, inverse = np.unique(cells, axis=0, return_inverse=True)
    sums = np.zeros(len(keys))
    np.add.at(sums, inverse.ravel(), values)
    return [tuple(k) for k in keys.tolist()], sums


def _describe_leg(leg: Leg) -> tuple[str, dict[str, Any]]:
    name = Command(leg.command).name if leg.command in Command._value2member_map_ else ""
    return (
        f"leg {leg.index} (item {leg.item}, {name or 'command'} {leg.command})",
        {"item": leg.item, "command": leg.command, "start_time_s": leg.start_time_s,
         "duration_s": leg.duration_s},
    )  # fmt: skip


def _describe_window(index: int, window: Window) -> tuple[str, dict[str, Any]]:
    middle = window.conops.reference_xy[len(window.conops.reference_xy) // 2]
    return (
        f"window {index} on leg {window.leg}, t = {window.start_time_s:.1f} s",
        {"leg": window.leg, "start_time_s": window.start_time_s,
         "duration_s": window.duration_s, "center_ned_m": middle.tolist()},
    )  # fmt: skip


def _describe_area(
    cell: tuple[int, int], size_m: float, frame: LocalFrame | None
) -> tuple[str, dict[str, Any]]:
    north, east = (cell[0] + 0.5) * size_m, (cell[1] + 0.5) * size_m
    detail: dict[str, Any] = {"center_ned_m": [north, east], "size_m": size_m}
    label = f"{size_m:.0f} m square at N {north:.0f} m, E {east:.0f} m"
    if frame is not None:
        lat, lon, _ = (float(v) for v in frame.to_wgs84(north, east))
        detail.update(latitude_deg=lat, longitude_deg=lon)
        label += f" ({lat:.5f}, {lon:.5f})"
    return label, detail

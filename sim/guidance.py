"""References that move by themselves: orbit, a position to approach, a velocity to follow.

Each source is a pure function of the current reference point (no hidden phase), so the
navigator can ask it as often as it likes.  Like PX4's trajectory generator, a source never
jumps the reference: a far position setpoint is approached at bounded speeds, which keeps
the linear hover model in the small-error regime its gain was designed for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Approach", "Orbit", "SpeedLimits", "Velocity"]

_ON_CIRCLE_M = 0.5  # closer than this to the orbit's circle (and altitude): orbiting


@dataclass(frozen=True)
class SpeedLimits:
    """Horizontal, climb and descent speed bounds in m/s."""

    xy: float
    up: float
    down: float

    def clip(self, velocity: np.ndarray) -> np.ndarray:
        v = np.asarray(velocity, dtype=float).copy()
        horizontal = math.hypot(v[0], v[1])
        if horizontal > self.xy:
            v[:2] *= self.xy / horizontal
        v[2] = min(max(v[2], -self.up), self.down)
        return v


@dataclass(frozen=True)
class Approach:
    """Move the reference toward ``target`` (NED) at ``limits``, then hold it there."""

    target: np.ndarray
    limits: SpeedLimits

    def advance(self, ref_pos: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        return _toward(ref_pos, self.target, self.limits, dt_s)

    def acceleration(self, ref_pos: np.ndarray) -> np.ndarray:
        return np.zeros(3)


@dataclass(frozen=True)
class Velocity:
    """Move the reference at a constant NED velocity (offboard velocity setpoints, sticks)."""

    velocity: np.ndarray

    def advance(self, ref_pos: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        return ref_pos + self.velocity * dt_s, self.velocity.copy()

    def acceleration(self, ref_pos: np.ndarray) -> np.ndarray:
        return np.zeros(3)


@dataclass(frozen=True)
class Orbit:
    """Circle ``center`` (NED, its down is the orbit altitude) at ``speed_m_s``.

    Off the circle the reference first flies straight to its nearest point at
    ``limits``, as PX4's orbit task does when it is started away from the circle.
    """

    center: np.ndarray
    radius_m: float
    speed_m_s: float
    clockwise: bool
    limits: SpeedLimits

    def advance(self, ref_pos: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        offset = ref_pos[:2] - self.center[:2]
        distance = math.hypot(*offset)
        angle = math.atan2(offset[1], offset[0]) if distance > 1e-6 else 0.0
        on_circle = (
            abs(distance - self.radius_m) < _ON_CIRCLE_M
            and abs(ref_pos[2] - self.center[2]) < _ON_CIRCLE_M
        )
        if not on_circle:
            return _toward(ref_pos, self._point_at(angle), self.limits, dt_s)
        sense = 1.0 if self.clockwise else -1.0  # clockwise from above: north -> east
        angle += sense * self.speed_m_s / self.radius_m * dt_s
        tangent = sense * np.array([-math.sin(angle), math.cos(angle), 0.0])
        return self._point_at(angle), tangent * self.speed_m_s

    def acceleration(self, ref_pos: np.ndarray) -> np.ndarray:
        """Centripetal, towards the centre, once on the circle."""
        inward = self.center[:2] - ref_pos[:2]
        distance = math.hypot(*inward)
        if abs(distance - self.radius_m) >= _ON_CIRCLE_M:
            return np.zeros(3)
        magnitude = self.speed_m_s**2 / self.radius_m
        return np.array([*(inward / distance * magnitude), 0.0])

    def _point_at(self, angle: float) -> np.ndarray:
        return np.array(
            [
                self.center[0] + self.radius_m * math.cos(angle),
                self.center[1] + self.radius_m * math.sin(angle),
                self.center[2],
            ]
        )


def _toward(
    ref_pos: np.ndarray, target: np.ndarray, limits: SpeedLimits, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """One step of the reference toward ``target`` within ``limits``."""
    delta = np.asarray(target, dtype=float) - ref_pos
    velocity = limits.clip(delta / dt_s)
    return ref_pos + velocity * dt_s, velocity if np.any(np.abs(delta) > 1e-9) else np.zeros(3)

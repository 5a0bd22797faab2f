"""Hazard-cause detection from telemetry: small, pure, debounced state machines.

Each signal (a health bit, an estimator flag, the GPS fix, the wind speed) goes through a
:class:`Debouncer`: it asserts after ``samples`` consecutive bad samples or after being bad
for ``hold_s`` seconds, whichever comes first, and clears after ``clear_samples`` consecutive
good ones.  Samples that carry no information (NaN wind, a sensor that is not present) are
skipped, so a telemetry gap neither raises nor clears a hazard.

Causes and their evidence (DESIGN section 6):

* rotor: ``SYS_STATUS`` motor-outputs health bit cleared.  A motor ``STATUSTEXT`` (warning or
  worse, matching :attr:`HazardConfig.motor_text_pattern`) within ``motor_text_window_s`` of a
  bad sample confirms it at once: two independent signals agreeing need no debouncing;
* sensor: ``ESTIMATOR_STATUS`` GPS_GLITCH, ``SYS_STATUS`` GPS health cleared, or a
  ``GPS_RAW_INT`` fix below ``min_fix_type``; any debounced signal raises the cause;
* wind: horizontal ``WIND_COV`` speed above ``wind_threshold_m_s``; it clears only after
  ``wind_clear_hold_s`` below it, so gusts dipping under the threshold do not flap it.

Time comes from the samples' ``time_s`` or the injected monotonic clock.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.link.telemetry import (
    EPH_UNKNOWN,
    ESTIMATOR_GPS_GLITCH,
    SENSOR_GPS,
    SENSOR_MOTOR_OUTPUTS,
    EstimatorStatus,
    GpsRawInt,
    StatusText,
    SysStatus,
    Telemetry,
    WindCov,
)
from prreach_gcs.service.errors import BadInputError

__all__ = ["Debouncer", "HazardChange", "HazardConfig", "HazardDetector"]

SEVERITY_WARNING = 4
GPS_FIX_3D = 3


@dataclass(frozen=True)
class HazardConfig:
    """Detection thresholds; the defaults suit telemetry at 10-50 Hz."""

    samples: int = 3
    hold_s: float = 0.5
    clear_samples: int = 10
    wind_threshold_m_s: float = 8.0
    # A wind clears only once it has stayed below the threshold this long: gusts (the city
    # model's Dryden box is +-60 % of the reference wind) dip below it many times a minute, and
    # each flap would be a new response and upload.
    wind_clear_hold_s: float = 10.0
    min_fix_type: int = GPS_FIX_3D
    max_eph: int | None = None  # HDOP * 100 above which the fix counts as degraded
    motor_text_pattern: str = r"\b(motor|esc|rotor)s?\b"
    motor_text_window_s: float = 2.0

    def __post_init__(self) -> None:
        if self.samples < 1 or self.clear_samples < 1:
            raise BadInputError(f"samples and clear_samples must be >= 1, got {self}")
        if not (self.hold_s > 0 and self.motor_text_window_s >= 0 and self.wind_clear_hold_s >= 0):
            raise BadInputError(
                f"hold_s must be > 0, motor_text_window_s and wind_clear_hold_s >= 0, got {self}"
            )
        if not (math.isfinite(self.wind_threshold_m_s) and self.wind_threshold_m_s > 0):
            raise BadInputError(f"wind threshold must be positive, got {self.wind_threshold_m_s}")


@dataclass(frozen=True)
class HazardChange:
    """A cause appeared (``detected``) or went away, with the signal that decided it."""

    cause: Cause
    detected: bool
    time_s: float
    signal: str
    details: dict[str, Any] = field(default_factory=dict)


class Debouncer:
    """``samples`` consecutive bad samples, or bad for ``hold_s``, assert; ``clear_samples``
    consecutive good ones, good for at least ``clear_hold_s``, clear."""

    def __init__(
        self, samples: int, hold_s: float, clear_samples: int, clear_hold_s: float = 0.0
    ) -> None:
        self.samples, self.hold_s, self.clear_samples = samples, hold_s, clear_samples
        self.clear_hold_s = clear_hold_s
        self.asserted = False
        self._run = 0  # consecutive samples disagreeing with the asserted state
        self._since_s: float | None = None  # when the current disagreeing run started

    def update(self, bad: bool | None, now_s: float) -> bool | None:
        """Feed one sample (None: no information); returns the new state on a change."""
        if bad is None:
            return None
        if bad == self.asserted:
            self._run, self._since_s = 0, None
            return None
        self._run += 1
        if self._since_s is None:
            self._since_s = now_s
        held_s = now_s - self._since_s
        if bad:
            flips = self._run >= self.samples or held_s >= self.hold_s
        else:
            flips = self._run >= self.clear_samples and held_s >= self.clear_hold_s
        if flips:
            self.force(bad)
            return bad
        return None

    @property
    def pending(self) -> int:
        """Consecutive samples so far that disagree with the current state."""
        return self._run

    def force(self, asserted: bool) -> None:
        self.asserted = asserted
        self._run, self._since_s = 0, None


class HazardDetector:
    """Watches one vehicle's telemetry; :meth:`feed` returns the cause changes it causes."""

    def __init__(
        self,
        config: HazardConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config or HazardConfig()
        self.clock = clock
        self._signals: dict[str, tuple[Cause, Debouncer]] = {
            name: (cause, self._debouncer(cause))
            for name, cause in (
                ("motor_health", Cause.ROTOR),
                ("gps_health", Cause.SENSOR),
                ("gps_glitch", Cause.SENSOR),
                ("gps_fix", Cause.SENSOR),
                ("wind", Cause.WIND),
            )
        }
        self._motor_text_s: float | None = None
        self._motor_text = ""
        self._pattern = re.compile(self.config.motor_text_pattern, re.IGNORECASE)
        self.wind_ned_m_s: tuple[float, float] | None = None

    @property
    def active(self) -> frozenset[Cause]:
        """Causes currently detected."""
        return frozenset(cause for cause, d in self._signals.values() if d.asserted)

    def feed(self, sample: Telemetry) -> list[HazardChange]:
        now_s = self.clock() if sample.time_s is None else sample.time_s
        before = self.active
        triggered: list[tuple[str, bool, dict[str, Any]]] = []
        if isinstance(sample, SysStatus):
            triggered += self._sys_status(sample, now_s)
        elif isinstance(sample, EstimatorStatus):
            bad = bool(sample.flags & ESTIMATOR_GPS_GLITCH)
            triggered += self._update("gps_glitch", bad, now_s, {"flags": sample.flags})
        elif isinstance(sample, GpsRawInt):
            triggered += self._update("gps_fix", self._fix_degraded(sample), now_s, _fix(sample))
        elif isinstance(sample, WindCov):
            triggered += self._wind(sample, now_s)
        elif isinstance(sample, StatusText):
            triggered += self._status_text(sample, now_s)
        return self._changes(before, triggered, now_s)

    # -- per message ----------------------------------------------------------------------
    def _sys_status(self, sample: SysStatus, now_s: float) -> list[tuple[str, bool, dict]]:
        motor_bad = sample.unhealthy(SENSOR_MOTOR_OUTPUTS)
        changes = []
        if motor_bad and self._recent_motor_text(now_s) and not self._asserted("motor_health"):
            self._signals["motor_health"][1].force(True)
            changes.append(("motor_health", True, {"statustext": self._motor_text}))
        else:
            changes += self._update("motor_health", motor_bad, now_s, {"health": sample.health})
        gps_bad = sample.unhealthy(SENSOR_GPS)
        return changes + self._update("gps_health", gps_bad, now_s, {"health": sample.health})

    def _status_text(self, sample: StatusText, now_s: float) -> list[tuple[str, bool, dict]]:
        if sample.severity > SEVERITY_WARNING or not self._pattern.search(sample.text):
            return []
        self._motor_text_s, self._motor_text = now_s, sample.text
        debouncer = self._signals["motor_health"][1]
        # A bad health sample already seen: the text confirms it now rather than later.
        if not debouncer.asserted and debouncer.pending > 0:
            debouncer.force(True)
            return [("motor_health", True, {"statustext": sample.text})]
        return []

    def _wind(self, sample: WindCov, now_s: float) -> list[tuple[str, bool, dict]]:
        if not (math.isfinite(sample.wind_x) and math.isfinite(sample.wind_y)):
            return []
        self.wind_ned_m_s = (sample.wind_x, sample.wind_y)
        speed = math.hypot(sample.wind_x, sample.wind_y)
        details = {"wind_n_m_s": sample.wind_x, "wind_e_m_s": sample.wind_y, "speed_m_s": speed}
        return self._update("wind", speed > self.config.wind_threshold_m_s, now_s, details)

    def _fix_degraded(self, sample: GpsRawInt) -> bool:
        if sample.fix_type < self.config.min_fix_type:
            return True
        limit = self.config.max_eph
        return limit is not None and sample.eph != EPH_UNKNOWN and sample.eph > limit

    # -- helpers --------------------------------------------------------------------------
    def _debouncer(self, cause: Cause) -> Debouncer:
        c = self.config
        clear_hold_s = c.wind_clear_hold_s if cause is Cause.WIND else 0.0
        return Debouncer(c.samples, c.hold_s, c.clear_samples, clear_hold_s)

    def _asserted(self, signal: str) -> bool:
        return self._signals[signal][1].asserted

    def _recent_motor_text(self, now_s: float) -> bool:
        last = self._motor_text_s
        return last is not None and 0 <= now_s - last <= self.config.motor_text_window_s

    def _update(
        self, signal: str, bad: bool | None, now_s: float, details: dict[str, Any]
    ) -> list[tuple[str, bool, dict]]:
        flipped = self._signals[signal][1].update(bad, now_s)
        return [] if flipped is None else [(signal, flipped, details)]

    def _changes(
        self, before: frozenset[Cause], triggered: list[tuple[str, bool, dict]], now_s: float
    ) -> list[HazardChange]:
        """Turn signal flips into cause changes: a cause clears only when all its signals do."""
        after = self.active
        changes = []
        for signal, _flipped, details in triggered:
            cause = self._signals[signal][0]
            if (cause in after) != (cause in before):
                changes.append(HazardChange(cause, cause in after, now_s, signal, details))
                before = before ^ {cause}
        return changes


def _fix(sample: GpsRawInt) -> dict[str, Any]:
    return {"fix_type": sample.fix_type, "satellites": sample.satellites_visible, "eph": sample.eph}

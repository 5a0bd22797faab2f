"""Hazard detection: debouncing, each cause's signals, NaN and missing telemetry."""

from __future__ import annotations

import math

import pytest

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.link.endpoint import Message
from prreach_gcs.link.telemetry import (
    ESTIMATOR_GPS_GLITCH,
    SENSOR_GPS,
    SENSOR_MOTOR_OUTPUTS,
    EstimatorStatus,
    GpsRawInt,
    StatusText,
    SysStatus,
    WindCov,
    sample_from_message,
)
from prreach_gcs.service.hazards import Debouncer, HazardConfig, HazardDetector

ALL = SENSOR_GPS | SENSOR_MOTOR_OUTPUTS | 0x3  # gyro, accel too


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s

    def advance(self, seconds: float) -> None:
        self.now_s += seconds


@pytest.fixture
def clock():
    return FakeClock()


def detector(clock, **config) -> HazardDetector:
    return HazardDetector(HazardConfig(**config), clock=clock)


def healthy() -> SysStatus:
    return SysStatus(present=ALL, enabled=ALL, health=ALL)


def without(bit: int) -> SysStatus:
    return SysStatus(present=ALL, enabled=ALL, health=ALL & ~bit)


def feed(det: HazardDetector, clock: FakeClock, samples, dt_s: float = 0.05):
    changes = []
    for sample in samples:
        changes += det.feed(sample)
        clock.advance(dt_s)
    return changes


# -- the debouncer --------------------------------------------------------------------------


def test_debouncer_asserts_after_n_consecutive_bad_samples():
    d = Debouncer(samples=3, hold_s=10.0, clear_samples=2)
    assert [d.update(True, t) for t in (0.0, 0.1)] == [None, None]
    assert d.update(True, 0.2) is True and d.asserted


def test_debouncer_a_good_sample_restarts_the_count():
    d = Debouncer(samples=3, hold_s=10.0, clear_samples=2)
    for t, bad in [(0.0, True), (0.1, True), (0.2, False), (0.3, True), (0.4, True)]:
        assert d.update(bad, t) is None
    assert d.update(True, 0.5) is True


def test_debouncer_asserts_after_hold_time_with_sparse_samples():
    d = Debouncer(samples=10, hold_s=1.0, clear_samples=2)
    assert d.update(True, 0.0) is None
    assert d.update(True, 0.9) is None
    assert d.update(True, 1.0) is True


def test_debouncer_clears_only_after_clear_samples_good_ones():
    d = Debouncer(samples=1, hold_s=1.0, clear_samples=3)
    assert d.update(True, 0.0) is True
    assert d.update(False, 0.1) is None and d.update(False, 0.2) is None
    assert d.update(True, 0.3) is None  # still asserted; the clearing run restarts
    assert [d.update(False, t) for t in (0.4, 0.5, 0.6)] == [None, None, False]


def test_debouncer_ignores_samples_without_information():
    d = Debouncer(samples=2, hold_s=1.0, clear_samples=2)
    assert d.update(True, 0.0) is None
    assert d.update(None, 0.1) is None
    assert d.update(True, 0.2) is True


@pytest.mark.parametrize(
    "config",
    [{"samples": 0}, {"clear_samples": 0}, {"hold_s": 0.0}, {"wind_threshold_m_s": math.nan}],
)
def test_invalid_config_is_refused(config):
    with pytest.raises(ValueError):
        HazardConfig(**config)


# -- rotor ----------------------------------------------------------------------------------


def test_motor_health_bit_cleared_is_detected_after_debouncing(clock):
    det = detector(clock, samples=3, hold_s=10.0)
    assert feed(det, clock, [healthy()] * 5) == []
    changes = feed(det, clock, [without(SENSOR_MOTOR_OUTPUTS)] * 3)
    assert [(c.cause, c.detected, c.signal) for c in changes] == [
        (Cause.ROTOR, True, "motor_health")
    ]
    assert det.active == {Cause.ROTOR}


def test_single_glitch_sample_is_not_a_hazard(clock):
    det = detector(clock, samples=3, hold_s=10.0)
    samples = [without(SENSOR_MOTOR_OUTPUTS), healthy()] * 10
    assert feed(det, clock, samples) == []


def test_motor_statustext_confirms_a_bad_sample_at_once(clock):
    det = detector(clock, samples=5, hold_s=10.0)
    assert det.feed(StatusText(severity=2, text="Motor 2 failure detected")) == []
    (change,) = det.feed(without(SENSOR_MOTOR_OUTPUTS))
    assert change.cause is Cause.ROTOR and change.details["statustext"].startswith("Motor 2")


def test_motor_statustext_after_a_bad_sample_confirms_it(clock):
    det = detector(clock, samples=5, hold_s=10.0)
    assert det.feed(without(SENSOR_MOTOR_OUTPUTS)) == []
    (change,) = det.feed(StatusText(severity=3, text="ESC failure"))
    assert change.detected and change.cause is Cause.ROTOR


def test_statustext_alone_or_stale_or_unrelated_does_not_detect(clock):
    det = detector(clock, samples=5, hold_s=10.0, motor_text_window_s=1.0)
    assert det.feed(StatusText(severity=2, text="motor failure")) == []
    assert det.feed(StatusText(severity=6, text="motor info")) == []  # only info
    clock.advance(2.0)  # the text is now older than the window
    assert det.feed(without(SENSOR_MOTOR_OUTPUTS)) == []
    assert det.feed(StatusText(severity=2, text="Takeoff detected")) == []
    assert det.active == frozenset()


def test_sensor_not_present_carries_no_information(clock):
    det = detector(clock, samples=1)
    absent = SysStatus(present=0, enabled=0, health=0)
    assert feed(det, clock, [absent] * 10) == []


# -- GPS ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("bad", "good", "signal"),
    [
        (
            EstimatorStatus(flags=ESTIMATOR_GPS_GLITCH | 0x1),
            EstimatorStatus(flags=0x1),
            "gps_glitch",
        ),
        (without(SENSOR_GPS), healthy(), "gps_health"),
        (GpsRawInt(fix_type=1, satellites_visible=3), GpsRawInt(fix_type=3), "gps_fix"),
    ],
)
def test_each_gps_signal_raises_and_clears_the_sensor_cause(clock, bad, good, signal):
    det = detector(clock, samples=2, clear_samples=3)
    (raised,) = feed(det, clock, [good, bad, bad])
    assert (raised.cause, raised.detected, raised.signal) == (Cause.SENSOR, True, signal)
    (cleared,) = feed(det, clock, [good] * 3)
    assert (cleared.cause, cleared.detected) == (Cause.SENSOR, False)


def test_sensor_cause_clears_only_when_every_gps_signal_is_good(clock):
    det = detector(clock, samples=1, clear_samples=1)
    assert [c.signal for c in det.feed(EstimatorStatus(flags=ESTIMATOR_GPS_GLITCH))] == [
        "gps_glitch"
    ]
    assert det.feed(GpsRawInt(fix_type=0)) == []  # same cause, already active
    assert det.feed(EstimatorStatus(flags=0)) == []  # the fix is still bad
    (cleared,) = det.feed(GpsRawInt(fix_type=3))
    assert not cleared.detected and det.active == frozenset()


def test_high_eph_counts_as_degraded_only_when_configured(clock):
    sloppy = GpsRawInt(fix_type=3, eph=900)
    assert feed(detector(clock, samples=1), clock, [sloppy]) == []
    assert len(feed(detector(clock, samples=1, max_eph=500), clock, [sloppy])) == 1
    unknown = GpsRawInt(fix_type=3, eph=65535)
    assert feed(detector(clock, samples=1, max_eph=500), clock, [unknown]) == []


# -- wind -----------------------------------------------------------------------------------


def test_wind_above_threshold_is_detected_with_its_vector(clock):
    det = detector(clock, samples=3, hold_s=10.0, wind_threshold_m_s=6.0)
    assert feed(det, clock, [WindCov(3.0, 4.0)] * 5) == []  # 5 m/s
    (change,) = feed(det, clock, [WindCov(6.0, 3.0)] * 3)  # 6.7 m/s
    assert change.cause is Cause.WIND
    assert change.details["speed_m_s"] == pytest.approx(math.hypot(6.0, 3.0))
    assert det.wind_ned_m_s == (6.0, 3.0)


def test_wind_hold_time_with_slow_telemetry(clock):
    det = detector(clock, samples=100, hold_s=1.0, wind_threshold_m_s=5.0)
    changes = feed(det, clock, [WindCov(0.0, 9.0)] * 4, dt_s=0.4)
    # samples at 100.0, 100.4, 100.8, 101.2: the first one at least 1 s after onset asserts
    assert [c.time_s for c in changes] == [pytest.approx(101.2)]


def test_a_wind_clears_only_after_its_hold_below_the_threshold(clock):
    det = detector(clock, samples=1, clear_samples=2, wind_threshold_m_s=5.0, wind_clear_hold_s=3.0)
    (raised,) = feed(det, clock, [WindCov(0.0, 9.0)])
    assert raised.detected
    gusty = [WindCov(0.0, 1.0)] * 5 + [WindCov(0.0, 9.0)]  # a 2.5 s lull, then a gust
    assert feed(det, clock, gusty * 3, dt_s=0.5) == [] and det.active == {Cause.WIND}
    (cleared,) = feed(det, clock, [WindCov(0.0, 1.0)] * 7, dt_s=0.5)
    assert not cleared.detected and det.active == frozenset()
    # the other signals keep clearing on their samples alone
    gps = detector(clock, samples=1, clear_samples=2, wind_clear_hold_s=3.0)
    feed(gps, clock, [GpsRawInt(fix_type=1)])
    assert len(feed(gps, clock, [GpsRawInt(fix_type=3)] * 2)) == 1


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_wind_is_ignored(clock, value):
    det = detector(clock, samples=2, wind_threshold_m_s=5.0)
    samples = [WindCov(9.0, 0.0), WindCov(value, value), WindCov(9.0, 0.0)]
    (change,) = feed(det, clock, samples)  # NaN neither resets nor counts
    assert change.cause is Cause.WIND
    assert det.wind_ned_m_s == (9.0, 0.0)


def test_sample_timestamps_override_the_clock(clock):
    det = detector(clock, samples=100, hold_s=1.0, wind_threshold_m_s=5.0)
    assert det.feed(WindCov(9.0, 0.0, time_s=10.0)) == []
    (change,) = det.feed(WindCov(9.0, 0.0, time_s=11.0))
    assert change.time_s == 11.0


def test_causes_are_independent(clock):
    det = detector(clock, samples=1, wind_threshold_m_s=5.0)
    feed(det, clock, [WindCov(9.0, 0.0), without(SENSOR_MOTOR_OUTPUTS | SENSOR_GPS)])
    assert det.active == {Cause.WIND, Cause.ROTOR, Cause.SENSOR}


# -- from decoded MAVLink messages ----------------------------------------------------------


def message(name: str, **fields) -> Message:
    return Message(name=name, msg_id=0, sysid=1, compid=1, fields=fields)


def test_samples_from_messages_drive_the_detector(clock):
    det = detector(clock, samples=1)
    status = message(
        "SYS_STATUS",
        onboard_control_sensors_present=ALL,
        onboard_control_sensors_enabled=ALL,
        onboard_control_sensors_health=ALL & ~SENSOR_GPS,
    )
    sample = sample_from_message(status, time_s=5.0)
    assert sample == SysStatus(ALL, ALL, ALL & ~SENSOR_GPS, 5.0)
    (change,) = det.feed(sample)
    assert change.cause is Cause.SENSOR and change.time_s == 5.0
    wind = sample_from_message(message("WIND_COV", wind_x=1.0, wind_y=9.0, wind_z=0.0))
    assert det.feed(wind)[0].cause is Cause.WIND


def test_statustext_and_other_messages():
    text = sample_from_message(message("STATUSTEXT", severity=2, text=b"Motor 1 failed\x00\x00"))
    assert text == StatusText(2, "Motor 1 failed")
    gps = sample_from_message(message("GPS_RAW_INT", fix_type=2, satellites_visible=4, eph=900))
    assert gps == GpsRawInt(2, 4, 900)
    assert sample_from_message(message("ESTIMATOR_STATUS", flags=0x400)) == EstimatorStatus(0x400)
    assert sample_from_message(message("ATTITUDE", roll=0.1)) is None

"""The hazard response: deadline, fallback, upload outcomes and the event trail."""

from __future__ import annotations

import itertools
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import pytest

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.evaluation import Claim
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.hazards import HazardChange
from prreach_gcs.service.online import OnlineRequest
from prreach_gcs.service.response import HazardResponder, VehicleState
from prreach_gcs.store import EventKind, GainOrigin, GainStatus, create_store

ONLINE_K = np.full((4, 12), 2.0)
OFFLINE_K = np.full((4, 12), 1.0)


@dataclass
class FakeEvaluation:
    step_risk: np.ndarray
    step_risk_exact: np.ndarray | None = None


@dataclass
class FakeGainSolution:
    verified: bool
    solve_time_s: float = 0.01
    baseline: FakeEvaluation = field(
        default_factory=lambda: FakeEvaluation(np.array([0.3]), np.array([0.2]))
    )
    result: FakeEvaluation = field(default_factory=lambda: FakeEvaluation(np.array([0.1])))

    def explain(self) -> str:
        return "fake"


@dataclass
class FakeSolved:
    cause: Cause
    verified: bool
    K: np.ndarray = field(default_factory=lambda: ONLINE_K)
    claimed: Claim | None = None

    @property
    def claim(self) -> Claim:
        if self.claimed is not None:
            return self.claimed
        return Claim.MEETS_THRESHOLDS if self.verified else Claim.NONE

    @property
    def solution(self) -> FakeGainSolution:
        return FakeGainSolution(self.verified)

    def explain(self) -> str:
        return self.solution.explain()


@dataclass
class FakePlanner:
    delay_s: float = 0.0
    verified: bool = True
    error: Exception | None = None
    config: AssessmentConfig = field(default_factory=AssessmentConfig)
    K_nom: np.ndarray = field(default_factory=lambda: np.zeros((4, 12)))
    report_delay_s: float = 0.0
    claim: Claim | None = None
    requests: list[dict] = field(default_factory=list)

    def request(self, cause, *, time_s, K_current, deadline_s, budget_share, **_):
        return OnlineRequest(cause, "person", time_s, None, None, None, None, K_current,
                             deadline_s, budget_share)  # fmt: skip

    def submit(self, executor, request):
        return executor.submit(self._start, request)

    def _start(self, request):  # as a worker starts a solve: the budget is what is left now
        budget = request.time_budget_s(time.monotonic())
        return self.solve(request.cause, time_s=request.mission_time_s,
                          K_current=request.K_current, time_budget_s=budget)  # fmt: skip

    def solve(self, cause, **request):
        self.requests.append(request)
        time.sleep(self.delay_s)
        if self.error:
            raise self.error
        return FakeSolved(cause, self.verified, claimed=self.claim)

    def risk_to_go(self, cause, K, **_):
        time.sleep(self.report_delay_s)
        return 1e-4 * (3.0 - float(np.mean(K)))  # LQR 3e-4, offline 2e-4, online 1e-4


@dataclass(frozen=True)
class Result:
    status: str
    message: str = ""
    elapsed_s: float = 0.02


class FakeVehicle:
    """Answers uploads with ``statuses`` in turn (the last repeats); remembers each upload."""

    def __init__(self, *statuses: str, delay_s: float = 0.0) -> None:
        self.statuses, self.delay_s = statuses or ("verified",), delay_s
        self.uploads: list[tuple[np.ndarray, int]] = []

    def __call__(self, K, gain_id):
        time.sleep(self.delay_s)
        status = self.statuses[min(len(self.uploads), len(self.statuses) - 1)]
        self.uploads.append((K, gain_id))
        return Result(status, f"{status} {gain_id}")


@pytest.fixture
def store(tmp_path):
    store = create_store(f"sqlite:///{tmp_path / 'r.db'}")
    yield store
    store.dispose()


def respond(store, planner, vehicle, *, offline=True, deadline_s=0.1):
    executor = ThreadPoolExecutor(max_workers=1)
    responder = HazardResponder(
        planner=planner,
        offline_gains={Cause.ROTOR: OFFLINE_K} if offline else {},
        upload=vehicle,
        store=store,
        executor=executor,
        gain_ids=itertools.count(10),
        deadline_s=deadline_s,
    )
    change = HazardChange(Cause.ROTOR, True, time.monotonic(), "motor_health", {"health": 7})
    try:
        outcome = responder.respond(change, VehicleState(mission_time_s=12.0))
        responder.drain(timeout_s=5.0)
        return outcome
    finally:
        executor.shutdown(wait=True)


def kinds(store):
    return [event.kind for event in store.events()]


def test_fast_online_solve_is_uploaded_and_verified(store):
    vehicle = FakeVehicle()
    outcome = respond(store, FakePlanner(), vehicle)
    assert kinds(store) == [
        EventKind.HAZARD_DETECTED, EventKind.SOLVE_STARTED, EventKind.SOLVE_FINISHED,
        EventKind.UPLOADED, EventKind.VERIFIED, EventKind.RISK_TO_GO,
    ]  # fmt: skip
    assert (outcome.active_origin, outcome.active_gain_id) == (GainOrigin.ONLINE, 10)
    assert outcome.latency_s is not None and outcome.latency_s < 1.0
    assert [gain_id for _, gain_id in vehicle.uploads] == [10]
    (gain_set,) = store.gain_sets()
    assert (gain_set.origin, gain_set.status, gain_set.gain_id) == (
        GainOrigin.ONLINE, GainStatus.VERIFIED, 10,
    )  # fmt: skip
    finished = store.events(kinds=[EventKind.SOLVE_FINISHED])[0]
    # Exact step risks when present, weighted by the chance of losing control in the step.
    q = AssessmentConfig().step_crash_probability
    assert finished.details["risk_before"] == pytest.approx(0.2 * q)
    assert finished.details["risk_after"] == pytest.approx(0.1 * q)
    verified = store.events(kinds=[EventKind.VERIFIED])[0]
    assert verified.details["since_detection_s"] >= 0 and verified.details["gain_id"] == 10


def test_late_solve_uploads_the_fallback_first_then_the_online_set(store):
    vehicle = FakeVehicle()
    outcome = respond(store, FakePlanner(delay_s=0.3), vehicle, deadline_s=0.05)
    assert kinds(store) == [
        EventKind.HAZARD_DETECTED, EventKind.SOLVE_STARTED,
        EventKind.FALLBACK_UPLOADED, EventKind.VERIFIED, EventKind.RISK_TO_GO,
        EventKind.SOLVE_FINISHED, EventKind.UPLOADED, EventKind.VERIFIED, EventKind.RISK_TO_GO,
    ]  # fmt: skip
    # Before: the vehicle's own LQR; after: the fallback, then the online set replacing it.
    steps = [(e.details["before"], e.details["after"]) for e in store.events(
        kinds=[EventKind.RISK_TO_GO])]  # fmt: skip
    assert steps == [pytest.approx((3e-4, 2e-4)), pytest.approx((3e-4, 1e-4))]
    assert np.array_equal(vehicle.uploads[0][0], OFFLINE_K)
    assert np.array_equal(vehicle.uploads[1][0], ONLINE_K)
    assert outcome.active_origin is GainOrigin.OFFLINE and outcome.active_gain_id == 10
    online = store.gain_sets()[-1]
    assert (online.origin, online.status, online.gain_id) == (
        GainOrigin.ONLINE, GainStatus.VERIFIED, 11,
    )  # fmt: skip
    fallback = store.events(kinds=[EventKind.FALLBACK_UPLOADED])[0]
    assert fallback.details["since_detection_s"] < 0.3  # did not wait for the solve


def test_solve_finishing_during_the_fallback_upload_is_still_flown(store):
    vehicle = FakeVehicle(delay_s=0.3)
    outcome = respond(store, FakePlanner(delay_s=0.1), vehicle, deadline_s=0.02)
    assert [gain_id for _, gain_id in vehicle.uploads] == [10, 11]
    assert outcome.active_origin is GainOrigin.OFFLINE  # the online set followed, later


def test_unverified_online_solve_leaves_the_fallback_active(store):
    outcome = respond(store, FakePlanner(verified=False), FakeVehicle())
    assert EventKind.UPLOADED not in kinds(store)
    assert outcome.active_origin is GainOrigin.OFFLINE


def test_solver_crash_is_recorded_and_answered_by_the_fallback(store):
    outcome = respond(store, FakePlanner(error=RuntimeError("boom")), FakeVehicle())
    failed = store.events(kinds=[EventKind.FAILED])
    assert len(failed) == 1 and "boom" in failed[0].details["error"]
    assert outcome.active_origin is GainOrigin.OFFLINE


def test_refused_upload_leaves_nothing_active_and_is_not_retried(store):
    vehicle = FakeVehicle("refused")
    outcome = respond(store, FakePlanner(), vehicle)
    assert EventKind.REFUSED in kinds(store) and EventKind.VERIFIED not in kinds(store)
    assert EventKind.RISK_TO_GO not in kinds(store)  # nothing new flies
    assert outcome.active_origin is None
    assert len(vehicle.uploads) == 1
    assert store.gain_sets()[0].status is GainStatus.REFUSED


def test_an_upload_the_link_failed_is_retried_under_a_new_gain_id(store):
    vehicle = FakeVehicle("failed", "verified")
    outcome = respond(store, FakePlanner(), vehicle)
    assert [gain_id for _, gain_id in vehicle.uploads] == [10, 11]
    assert (outcome.active_origin, outcome.active_gain_id) == (GainOrigin.ONLINE, 11)
    assert [g.status for g in store.gain_sets()] == [GainStatus.FAILED, GainStatus.VERIFIED]
    attempts = [e.details["attempt"] for e in store.events(kinds=[EventKind.UPLOADED])]
    assert attempts == [1, 2]


def test_a_link_that_keeps_failing_ends_in_recorded_failures(store):
    vehicle = FakeVehicle("failed")
    outcome = respond(store, FakePlanner(), vehicle)
    assert outcome.active_origin is None
    assert len(vehicle.uploads) == 3  # the responder's default upload_attempts
    assert all(g.status is GainStatus.FAILED for g in store.gain_sets())
    assert len(store.events(kinds=[EventKind.FAILED])) == 3


def test_missing_fallback_is_a_recorded_failure(store):
    outcome = respond(store, FakePlanner(delay_s=0.2), FakeVehicle(), offline=False,
                      deadline_s=0.02)  # fmt: skip
    failed = store.events(kinds=[EventKind.FAILED])
    assert failed[0].details["stage"] == "fallback"
    assert outcome.active_origin is None  # nothing verified before the late solve
    assert store.gain_sets()[0].origin is GainOrigin.ONLINE


def test_a_newer_response_supersedes_a_late_solve(store):
    executor = ThreadPoolExecutor(max_workers=2)
    vehicle = FakeVehicle()
    responder = HazardResponder(
        planner=FakePlanner(delay_s=0.3), offline_gains={Cause.ROTOR: OFFLINE_K},
        upload=vehicle, store=store, executor=executor, gain_ids=itertools.count(10),
        deadline_s=0.02,
    )  # fmt: skip
    state = VehicleState(mission_time_s=12.0)
    try:
        for _ in range(2):  # the second detection arrives while the first solve still runs
            change = HazardChange(Cause.ROTOR, True, time.monotonic(), "motor_health")
            responder.respond(change, state)
        responder.drain(timeout_s=5.0)
    finally:
        executor.shutdown(wait=True)
    origins = [g.origin for g in store.gain_sets()]
    assert origins == [GainOrigin.OFFLINE, GainOrigin.OFFLINE, GainOrigin.ONLINE]
    superseded = [e for e in store.events(kinds=[EventKind.FAILED])
                  if e.details.get("error") == "superseded by a newer response"]  # fmt: skip
    assert len(superseded) == 1


def test_the_rest_of_flight_report_never_holds_up_the_response(store):
    executor, reporter = ThreadPoolExecutor(max_workers=1), ThreadPoolExecutor(max_workers=1)
    responder = HazardResponder(
        planner=FakePlanner(report_delay_s=0.4), offline_gains={Cause.ROTOR: OFFLINE_K},
        upload=FakeVehicle(), store=store, executor=executor, gain_ids=itertools.count(10),
        reporter=reporter,
    )  # fmt: skip
    change = HazardChange(Cause.ROTOR, True, time.monotonic(), "motor_health")
    started = time.monotonic()
    try:
        outcome = responder.respond(change, VehicleState(mission_time_s=12.0))
        took_s = time.monotonic() - started
        assert outcome.active_origin is GainOrigin.ONLINE
        assert EventKind.RISK_TO_GO not in kinds(store)  # still being computed
    finally:
        reporter.shutdown(wait=True)
        executor.shutdown(wait=True)
    assert took_s < 0.3, f"respond() waited for the report ({took_s:.2f} s)"
    (report,) = store.events(kinds=[EventKind.RISK_TO_GO])
    assert (report.details["before"], report.details["after"]) == pytest.approx((3e-4, 1e-4))


@dataclass
class FallbackAgainPlanner(FakePlanner):
    """An online solve that ends where the offline set already is."""

    def solve(self, cause, **kwargs):
        super().solve(cause, **kwargs)
        return FakeSolved(cause, True, OFFLINE_K)


def test_a_late_online_set_identical_to_the_fallback_is_not_uploaded_again(store):
    vehicle = FakeVehicle()
    outcome = respond(store, FallbackAgainPlanner(delay_s=0.3), vehicle, deadline_s=0.05)
    assert [K.tolist() for K, _ in vehicle.uploads] == [OFFLINE_K.tolist()], "uploaded once"
    assert outcome.active_origin is GainOrigin.OFFLINE
    assert len(store.gain_sets()) == 1


def test_a_set_that_only_improves_on_the_fallback_is_flown_under_that_claim(store):
    planner = FakePlanner(verified=False, claim=Claim.IMPROVES_ON_CURRENT)
    outcome = respond(store, planner, FakeVehicle())
    assert EventKind.FALLBACK_UPLOADED not in kinds(store)
    assert outcome.active_origin is GainOrigin.ONLINE
    (gain_set,) = store.gain_sets()
    assert gain_set.details["claim"] == "improves_on_current"
    for kind in (EventKind.SOLVE_FINISHED, EventKind.UPLOADED, EventKind.VERIFIED):
        assert store.events(kinds=[kind])[0].details["claim"] == "improves_on_current"
    # "Current" is what would fly without the online set: the fallback.
    (request,) = planner.requests
    assert np.array_equal(request["K_current"], OFFLINE_K)


def test_the_solver_gets_the_deadline_as_its_anytime_budget(store):
    planner = FakePlanner()
    respond(store, planner, FakeVehicle(), deadline_s=0.1)
    (request,) = planner.requests
    assert 0.0 < request["time_budget_s"] <= 0.1


def test_fallback_records_name_their_claim(store):
    respond(store, FakePlanner(verified=False), FakeVehicle())
    (gain_set,) = store.gain_sets()
    assert gain_set.origin is GainOrigin.OFFLINE and gain_set.details["claim"] == "none"
    uploaded = store.events(kinds=[EventKind.FALLBACK_UPLOADED])[0]
    assert uploaded.details["claim"] == "none"  # this responder was given no claim for it

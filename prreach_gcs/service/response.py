"""The response to a detected hazard cause: solve online, fall back if late, upload, verify.

:meth:`HazardResponder.respond` runs in the service's response thread (never the telemetry
thread): it submits the PRR-online solve to a worker pool (the service's worker processes, at
the priority of hazard responses), with what is left of ``deadline_s`` when a worker starts it
as the solver's anytime budget, and waits at most ``deadline_s``.  In time and carrying a
claim (``meets_thresholds``, or ``improves_on_current``: no riskier on the exact map over the
window than the set that would fly instead), the online set is uploaded.  Late, failed or
without a claim, the cause's precomputed PRR-offline set is uploaded first
(``fallback_uploaded``); a late online solve with a claim still replaces it, from a worker, so
the response thread is free for the next hazard (unless a newer response has started: then
the late set is stale and dropped).  Every gain-set record and upload event names its
``claim``.  Every
step is an event with both clocks and the latency from detection, and every uploaded set is a
gain-set record whose status is the upload's outcome; uploads never interleave.  An upload
the link failed is retried (``upload_attempts``) under a fresh gain id; a refusal is final.
The upload itself (stage, read back, commit, verify: DESIGN section 6) is injected, so this
module needs no MAVLink.

At ~425 lines this is just over the project's 400: one class whose stages (solve, wait,
fall back, upload, late replacement, risk-to-go report) share the responder's state (the
active gains, the response generation that marks late sets stale, the upload lock); split,
that state and its locking would be spread over several modules.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Executor, Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, Protocol

import numpy as np

from prreach_gcs.domain import GainStatus
from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.evaluation import Claim
from prreach_gcs.engine.risk import total_risk
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.hazards import HazardChange
from prreach_gcs.service.online import OnlinePlanner, OnlineSolution
from prreach_gcs.service.rest_of_flight import (
    Contingencies,
    Reports,
    VehicleState,
    rest_of_flight,
)
from prreach_gcs.store import EventKind, GainOrigin, Store
from prreach_gcs.store.models import utc_now

__all__ = ["HazardResponder", "ResponseOutcome", "UploadResult", "VehicleState"]

log = logging.getLogger(__name__)

# Share of the time left before the deadline that the solver may spend (its anytime budget);
# the rest covers handing the result back and the exact check of the last iterate.
SOLVE_SHARE = 0.8


class UploadResult(Protocol):
    """What an upload reports (``prreach_gcs.link.GainUploadResult`` satisfies it)."""

    @property
    def status(self) -> GainStatus | str: ...  # verified, refused or failed

    @property
    def message(self) -> str: ...

    @property
    def elapsed_s(self) -> float: ...


Upload = Callable[[np.ndarray, int], UploadResult]


@dataclass(frozen=True)
class ResponseOutcome:
    """What ended up on the vehicle: the last verified set, if any."""

    cause: Cause
    active_origin: GainOrigin | None
    active_gain_id: int | None
    latency_s: float | None  # detection to verified, on the monotonic clock


class HazardResponder:
    """Answers hazard causes of one vehicle; see the module docstring."""

    def __init__(
        self,
        *,
        planner: OnlinePlanner,
        offline_gains: Mapping[Cause, np.ndarray],
        upload: Upload,
        store: Store,
        executor: Executor,
        gain_ids: Iterator[int],
        vehicle_id: int | None = None,
        flight_id: int | None = None,
        deadline_s: float = 0.15,
        upload_attempts: int = 3,
        reporter: Executor | None = None,
        offline_claims: Mapping[Cause, Claim] | None = None,
        contingencies: Contingencies | None = None,
        reports: Reports | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if upload_attempts < 1:
            raise BadInputError(f"upload_attempts must be >= 1, got {upload_attempts}")
        self.planner, self.offline_gains = planner, dict(offline_gains)
        # What each fallback set is shown to do (the cause's LQR, when no offline set holds,
        # carries no claim of ours).
        self.offline_claims = {c: (offline_claims or {}).get(c, Claim.NONE) for c in offline_gains}
        self.upload, self.store, self.executor = upload, store, executor
        self.gain_ids = gain_ids
        self.vehicle_id, self.flight_id = vehicle_id, flight_id
        self.deadline_s, self.upload_attempts, self.clock = deadline_s, upload_attempts, clock
        # Rest-of-flight reports take up to seconds on a long mission: on their own thread, so
        # they never hold the response thread or a solver worker (None: inline, for tests).
        self.reporter = reporter
        # After each risk-to-go report: the vehicle's options ranked (None: not ranked).
        self.contingencies = contingencies
        # Where the reports are computed (a worker process); None: here, with the planner.
        self.reports = reports
        # What the vehicle flies: its own LQR until a set of ours is verified on it.
        self.active_K: np.ndarray = planner.K_nom
        self._verified_K: np.ndarray | None = None  # verified on it by the current response
        # Uploads from the response thread and from late solves must never interleave: two
        # matrices staged at once could be committed as one.
        self._upload_lock = threading.Lock()
        self._lock = threading.Lock()
        self._generation = 0
        self._late: list[Future[None]] = []

    def respond(self, change: HazardChange, state: VehicleState) -> ResponseOutcome:
        """Handle one ``detected`` change; blocks for the deadline and the fallback upload.

        A solve that misses the deadline is not waited for: when it finishes, a worker
        uploads it unless a newer response has started meanwhile (its set would be stale).
        The returned outcome is what was verified before returning; see :meth:`drain`.
        """
        cause, detected_s = change.cause, change.time_s
        K_before = self.active_K
        with self._lock:
            self._generation += 1
            generation = self._generation
            self._verified_K = None  # each response confirms its own set on the vehicle
        future = self._submit_solve(cause, state, detected_s)  # first: the records can wait
        self._event(EventKind.HAZARD_DETECTED, detected_s, at_s=detected_s, cause=cause.value,
                    signal=change.signal, **change.details)  # fmt: skip
        self._event(EventKind.SOLVE_STARTED, detected_s, cause=cause.value,
                    mission_time_s=state.mission_time_s)  # fmt: skip
        remaining = self.deadline_s - (self.clock() - detected_s)
        solved = self._wait(future, max(0.0, remaining), detected_s)
        late = solved is None and not future.done()  # not merely failed
        outcome = ResponseOutcome(cause, None, None, None)
        if not _flyable(solved):
            outcome = self._fallback(cause, detected_s, outcome)
        if late:
            # A callback, not a task waiting in the pool: waiters there could starve the solves.
            done: Future[None] = Future()
            self._late.append(done)
            future.add_done_callback(
                lambda solve: self._fly_late(solve, generation, detected_s, done, state, K_before)
            )
        elif solved is not None and _flyable(solved):
            outcome = self._fly_online(solved, detected_s, outcome)
        if outcome.active_gain_id is not None:
            self._record_risk_to_go(cause, detected_s, state, K_before)
        return outcome

    def drain(self, timeout_s: float | None = None) -> None:
        """Wait until every late solve has been flown or dropped (tests, shutdown)."""
        while self._late:
            self._late.pop(0).result(timeout=timeout_s)

    def _fly_late(
        self,
        future: Future[OnlineSolution],
        generation: int,
        detected_s: float,
        done: Future[None],
        state: VehicleState,
        K_before: np.ndarray,
    ) -> None:
        try:
            solved = self._wait(future, None, detected_s)
            if solved is not None and _flyable(solved):
                outcome = ResponseOutcome(solved.cause, None, None, None)
                outcome = self._fly_online(solved, detected_s, outcome, generation)
                if outcome.active_gain_id is not None:
                    self._record_risk_to_go(solved.cause, detected_s, state, K_before)
        except Exception as error:  # callbacks' exceptions are otherwise only logged
            self._event(EventKind.FAILED, detected_s, stage="late online upload", error=repr(error))
        finally:
            done.set_result(None)

    def _fly_online(
        self,
        solved: OnlineSolution,
        detected_s: float,
        outcome: ResponseOutcome,
        generation: int | None = None,
    ) -> ResponseOutcome:
        if self._verified_K is not None and np.array_equal(solved.K, self._verified_K):
            # e.g. the online set is the fallback just verified: uploading it again changes
            # nothing on the vehicle and costs a gain id and ~100 round trips
            log.info("online %s set equals the one flown: not uploaded again", solved.cause.value)
            return outcome
        return self._upload(
            solved.K, GainOrigin.ONLINE, solved.cause, detected_s, outcome, EventKind.UPLOADED,
            details={"solve_time_s": solved.solution.solve_time_s, "claim": solved.claim.value},
            generation=generation,
        )  # fmt: skip

    # -- steps ----------------------------------------------------------------------------
    def _submit_solve(
        self, cause: Cause, state: VehicleState, detected_s: float
    ) -> Future[OnlineSolution]:
        """The online solve, judged against what would fly without it (the fallback, else the
        current gains), on the solver's own anytime budget: what is left of the deadline when
        a worker starts it.  A refusal (a full queue) is the solve's failure: the fallback."""
        left_s = self.deadline_s - (self.clock() - detected_s)
        request = self.planner.request(
            cause,
            time_s=state.mission_time_s,
            error_state=state.error_state,
            wind_ned_m_s=state.wind_ned_m_s,
            K_current=self.offline_gains.get(cause, self.active_K),
            deadline_s=time.monotonic() + left_s,  # the workers' clock, whatever ours is
            budget_share=SOLVE_SHARE,
        )
        try:
            return self.planner.submit(self.executor, request)
        except Exception as error:
            refused: Future[OnlineSolution] = Future()
            refused.set_exception(error)
            return refused

    def _wait(
        self, future: Future[OnlineSolution], timeout_s: float | None, detected_s: float
    ) -> OnlineSolution | None:
        try:
            solved = future.result(timeout=timeout_s)
        except FutureTimeout:
            return None
        except Exception as error:  # a solver crash must not stop the fallback
            self._event(EventKind.FAILED, detected_s, stage="solve", error=repr(error))
            return None
        self._event(
            EventKind.SOLVE_FINISHED,
            detected_s,
            cause=solved.cause.value,
            verified=solved.verified,
            claim=solved.claim.value,
            solve_time_s=solved.solution.solve_time_s,
            explanation=solved.explain(),
            # Risk-to-go over the online horizon before and after, weighted by the chance of
            # losing control in each step like the assessment's (unweighted, a city is ~1).
            risk_before=_risk(solved.solution.baseline, self.planner.config.step_crash_probability),
            risk_after=_risk(solved.solution.result, self.planner.config.step_crash_probability),
        )
        return solved

    def _fallback(
        self, cause: Cause, detected_s: float, outcome: ResponseOutcome
    ) -> ResponseOutcome:
        K = self.offline_gains.get(cause)
        if K is None:
            self._event(EventKind.FAILED, detected_s, stage="fallback", cause=cause.value,
                        error="no precomputed gain set for this cause")  # fmt: skip
            return outcome
        claim = self.offline_claims.get(cause, Claim.NONE).value
        return self._upload(K, GainOrigin.OFFLINE, cause, detected_s, outcome,
                            EventKind.FALLBACK_UPLOADED, details={"claim": claim})  # fmt: skip

    def _upload(
        self,
        K: np.ndarray,
        origin: GainOrigin,
        cause: Cause,
        detected_s: float,
        outcome: ResponseOutcome,
        kind: EventKind,
        details: dict[str, Any] | None = None,
        generation: int | None = None,
    ) -> ResponseOutcome:
        """Upload ``K``, again after a link failure; with ``generation``, only while current.

        A refusal is the vehicle's verdict on the set and is not retried; a failure (the link
        lost replies) is, each attempt under a new gain id so no echo is ambiguous.
        """
        for attempt in range(1, self.upload_attempts + 1):
            with self._upload_lock:
                if generation is not None and generation != self._generation:
                    self._event(EventKind.FAILED, detected_s, stage="late online upload",
                                cause=cause.value,
                                error="superseded by a newer response")  # fmt: skip
                    return outcome
                status, verified = self._upload_once(
                    K, origin, cause, detected_s, kind, details, attempt
                )
            if verified is not None:
                return verified
            if status is GainStatus.REFUSED:
                return outcome
        return outcome

    def _upload_once(
        self,
        K: np.ndarray,
        origin: GainOrigin,
        cause: Cause,
        detected_s: float,
        kind: EventKind,
        details: dict[str, Any] | None,
        attempt: int,
    ) -> tuple[GainStatus, ResponseOutcome | None]:
        gain_id = next(self.gain_ids)
        record = self.store.add_gain_set(
            K, origin=origin, cause=cause.value, vehicle_id=self.vehicle_id,
            flight_id=self.flight_id, details=details,
        )  # fmt: skip
        started_s = self.clock()
        result = self.upload(K, gain_id)
        finished_s = self.clock()
        status = GainStatus(result.status)  # a plain value from a fake or another link
        self.store.set_gain_status(record.id, status, gain_id=gain_id,
                                   details={"message": result.message})  # fmt: skip
        common = {"cause": cause.value, "gain_set_id": record.id, "gain_id": gain_id,
                  "origin": origin.value, "upload_s": result.elapsed_s, "attempt": attempt,
                  "claim": (details or {}).get("claim", Claim.NONE.value)}  # fmt: skip
        # Stamped when they happened, not when written: the latency is the vehicle's, not the
        # database's.
        self._event(kind, detected_s, at_s=started_s, **common)
        final = {GainStatus.VERIFIED: EventKind.VERIFIED, GainStatus.REFUSED: EventKind.REFUSED}
        self._event(final.get(status, EventKind.FAILED), detected_s, at_s=finished_s,
                    message=result.message, **common)  # fmt: skip
        if status is not GainStatus.VERIFIED:
            return status, None
        self.active_K = self._verified_K = K
        return status, ResponseOutcome(cause, origin, gain_id, finished_s - detected_s)

    def _record_risk_to_go(
        self, cause: Cause, detected_s: float, state: VehicleState, K_before: np.ndarray
    ) -> None:
        """Report the rest of the flight's risk with the gains flown before and now."""
        gains = (K_before, self.active_K)
        if self.reporter is None:
            self._report_risk_to_go(cause, detected_s, state, gains)
        else:
            self.reporter.submit(self._report_risk_to_go, cause, detected_s, state, gains)

    def _report_risk_to_go(
        self,
        cause: Cause,
        detected_s: float,
        state: VehicleState,
        gains: tuple[np.ndarray, np.ndarray],
    ) -> None:
        try:
            if self.reports is None:
                report = rest_of_flight(self.planner, self.contingencies, cause, gains, state)
            else:
                report = self.reports(cause, gains, state)
        except Exception as error:  # a report must not undo a verified response
            self._event(EventKind.FAILED, detected_s, stage="risk-to-go", error=repr(error))
            return
        self._event(EventKind.RISK_TO_GO, detected_s, cause=cause.value,
                    mission_time_s=state.mission_time_s, before=report.before,
                    after=report.after)  # fmt: skip
        if report.error is not None:  # advice must not undo a verified response either
            self._event(EventKind.FAILED, detected_s, stage="contingencies", error=report.error)
        elif report.options is not None:
            self._event(EventKind.CONTINGENCIES, detected_s, cause=cause.value,
                        mission_time_s=state.mission_time_s,
                        best=report.options[0].action.value,
                        ranking=[option.to_dict() for option in report.options])  # fmt: skip

    def _event(
        self,
        kind: EventKind,
        detected_s: float | None,
        *,
        at_s: float | None = None,
        **details: Any,
    ) -> None:
        written_s = self.clock()
        now_s = written_s if at_s is None else at_s
        if detected_s is not None:
            details["since_detection_s"] = now_s - detected_s
        self.store.record_event(
            kind,
            vehicle_id=self.vehicle_id,
            flight_id=self.flight_id,
            monotonic_s=now_s,
            wall_time=utc_now() - timedelta(seconds=written_s - now_s),  # both clocks agree
            details=_jsonable(details),
        )


def _flyable(solved: OnlineSolution | None) -> bool:
    """An online set is uploaded only under a claim: it meets the thresholds, or (when they
    cannot be met) it is no riskier over the window than what would fly instead."""
    return solved is not None and solved.claim in (
        Claim.MEETS_THRESHOLDS,
        Claim.IMPROVES_ON_CURRENT,
    )


def _risk(evaluation: Any, step_crash_probability: float) -> float | None:
    """``1 - prod(1 - q p_k)`` of an engine evaluation, exact step risks when computed."""
    exact = getattr(evaluation, "step_risk_exact", None)
    steps = exact if exact is not None else getattr(evaluation, "step_risk", None)
    if steps is None:
        return None
    return total_risk(step_crash_probability * np.asarray(steps))


def _jsonable(details: dict[str, Any]) -> dict[str, Any]:
    """Plain JSON values (numpy scalars from telemetry and the engine included)."""
    return {
        key: value.item() if isinstance(value, np.generic) else value
        for key, value in details.items()
    }

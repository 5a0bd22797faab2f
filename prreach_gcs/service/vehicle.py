"""One vehicle as the service sees it: telemetry, mission sync, assessment, arm gate, response.

A :class:`VehicleSession` owns three threads so that nothing slow ever sits on the telemetry
path: the telemetry thread (decodes, detects hazards, answers arm authorisation requests), a
sync thread (downloads the mission with its fence and rally points and has it assessed, with
its PRR-offline gains, in the service's worker pool) and a response thread (runs
:class:`~prreach_gcs.service.response.HazardResponder`, whose online solves and reports go to
that pool first).  The numerics run in the pool's worker processes
(:mod:`prreach_gcs.service.workers`); these threads only wait for them.  The mission is
re-downloaded on connect, when ``MISSION_CURRENT.total`` changes and every ``mission_poll_s``
while disarmed (PX4 announces no mission id, so an edit that keeps the item count is caught by
the poll).

At ~740 lines this is over the project's 400: it is one class whose three threads share the
session's state (mission, assessment, responder, flight), and splitting it would spread that
state, and the locking discipline around it, over several modules.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from prreach_gcs.engine.dynamics import N_STATES, Cause
from prreach_gcs.engine.evaluation import Claim
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import (
    CommandClient,
    FenceDecodeError,
    FenceZone,
    GainUploadResult,
    LinkError,
    LinkRouter,
    Message,
    MissionClient,
    MissionType,
    ParamClient,
    RallyPoint,
    decode_fence,
    decode_rally,
    message_id,
    send_command_ack,
    upload_gain_set,
)
from prreach_gcs.link.gains import GAIN_ID_PARAM, GainStatus
from prreach_gcs.link.ids import Command, Result
from prreach_gcs.link.telemetry import home_position, is_armed, local_position, sample_from_message
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.mission import Home, Mission, MissionError, format_plan
from prreach_gcs.service.arm import arm_decision
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, assess_mission
from prreach_gcs.service.contingencies import (
    Action,
    CommandedContingency,
    ContingencyError,
    contingency_command,
    planner_contingencies,
)
from prreach_gcs.service.convert import mission_from_link_items
from prreach_gcs.service.errors import BadInputError
from prreach_gcs.service.geometry import PngRenderer, assessment_artifacts
from prreach_gcs.service.hazards import HazardChange, HazardConfig, HazardDetector
from prreach_gcs.service.online import OnlinePlanner, OnlineSolver
from prreach_gcs.service.priority import ResponsesInProgress
from prreach_gcs.service.records import save_artifacts_of, save_assessment, stored_offline_sets
from prreach_gcs.service.response import HazardResponder
from prreach_gcs.service.rest_of_flight import Reports, RiskReport, VehicleState
from prreach_gcs.service.workers import (
    PoolClosedError,
    Priority,
    QueueFullError,
    WorkPool,
    assess_on_worker_map,
    report_on_worker,
)
from prreach_gcs.store import EventKind, Store

__all__ = ["ServiceConfig", "VehicleSession"]

log = logging.getLogger(__name__)

HAZARD_MESSAGES = (
    "SYS_STATUS",
    "ESTIMATOR_STATUS",
    "GPS_RAW_INT",
    "WIND_COV",
    "LOCAL_POSITION_NED",
)
MAX_DEADLINE_S = 10.0  # longer, and the vehicle flies the hazard unanswered meanwhile


@dataclass(frozen=True)
class ServiceConfig:
    """How the service judges and answers; the assessment's threshold gates arming."""

    assessment: AssessmentConfig = field(default_factory=AssessmentConfig)
    hazards: HazardConfig = field(default_factory=HazardConfig)
    # Late solves still fly, after the fallback: a short deadline bounds the time to a safe set.
    response_deadline_s: float = 0.05
    heartbeat_timeout_s: float = 3.0
    # A dead replica's vehicles are taken over within this (see prreach_gcs.service.lease).
    lease_ttl_s: float = 3.0
    mission_poll_s: float = 10.0
    arm_validity_s: float = 60.0  # how long an authorisation lasts (COMMAND_ACK result_param2)
    # Detection latency is samples / rate: at PX4's default 1-5 Hz three samples take 0.6-3 s.
    hazard_message_rate_hz: float = 50.0

    def __post_init__(self) -> None:
        for name in ("response_deadline_s", "heartbeat_timeout_s", "mission_poll_s",
                     "arm_validity_s", "hazard_message_rate_hz"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        if self.response_deadline_s > MAX_DEADLINE_S:
            raise ValueError(
                f"response deadline {self.response_deadline_s:g} s is over the limit of "
                f"{MAX_DEADLINE_S:g} s"
            )


class _GainIds:
    """The vehicle's ``PRR_GAIN_ID`` sequence, one per session and shared by its responders:
    an id is never used twice, even when a new responder (a mission assessed again) or a lease
    taken reads the vehicle's active id while an upload of the next one is under way."""

    def __init__(self) -> None:
        self._last = 0
        self._lock = threading.Lock()  # the response thread and late uploads both draw

    def __iter__(self) -> _GainIds:
        return self

    def __next__(self) -> int:
        with self._lock:
            self._last += 1
            return self._last

    def after(self, active: int) -> None:
        """Continue after ``active`` (the vehicle's), unless already past it."""
        with self._lock:
            self._last = max(self._last, active)


@dataclass
class _Kinematics:
    time_s: float = 0.0
    position_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))


class VehicleSession:
    """Everything the service does for one vehicle (system id ``sysid``) on one link."""

    def __init__(
        self,
        *,
        router: LinkRouter,
        key: str,
        sysid: int,
        gcs_sysid: int,
        store: Store,
        hazard_map: NamedMap,
        work: WorkPool,
        config: ServiceConfig | None = None,
        solver: OnlineSolver | None = None,
        clock: Callable[[], float] = time.monotonic,
        may_command: Callable[[], bool] = lambda: True,
        render_png: PngRenderer | None = None,
        responses: ResponsesInProgress | None = None,
    ) -> None:
        if hazard_map.frame is None:
            raise BadInputError(f"map {hazard_map.name!r} has no geographic frame")
        self.router, self.sysid, self.gcs_sysid, self.store = router, sysid, gcs_sysid, store
        self.map, self.frame = hazard_map, hazard_map.frame
        self.config = config or ServiceConfig()
        self.clock, self.work = clock, work
        # The in-process half of online solves (the workers hold the other, see online.py).
        self.solver = solver or OnlineSolver(hazard_map.maps, self.config.assessment)
        # False while another replica holds this vehicle's lease: then we only watch
        # (telemetry, mission, assessment) and never send it a command or a gain set.
        self.may_command = may_command
        self._unanswered: set[Cause] = set()  # hazards seen while not commanding
        self._took_command = threading.Event()  # set by the lease thread, read by telemetry
        self.render_png = render_png  # the plot of each assessment, if given
        self.responses = responses or ResponsesInProgress()  # the service's, shared
        self.vehicle_id = store.upsert_vehicle(key, system_id=sysid).id
        store.close_open_flights(self.vehicle_id)  # left open by a service that was killed
        self.detector = HazardDetector(self.config.hazards, clock=clock)
        self.home: Home | None = None
        self._home_frame: LocalFrame | None = None
        self.mission: Mission | None = None
        self.fence: tuple[FenceZone, ...] = ()  # downloaded with the mission
        self.rally: tuple[RallyPoint, ...] = ()
        self.assessment: MissionAssessment | None = None
        self.responder: HazardResponder | None = None
        self.planner: OnlinePlanner | None = None
        self.flight_id: int | None = None
        self.mission_record_id: int | None = None
        self.connected = False
        self.assessing = False
        self.custom_mode: int | None = None  # PX4's, from the last HEARTBEAT
        self.arm_threshold = self.config.assessment.threshold  # an operator may change it
        self.kinematics = _Kinematics()
        self._last_heartbeat_s = -np.inf
        self._mission_key: tuple[int, int] | None = None
        self._next_poll_s = 0.0
        self._armed = False
        self._stop = threading.Event()
        self._pending: dict[Cause, HazardChange] = {}  # detected before a responder existed
        self._pending_lock = threading.Lock()
        self._mission_synced = False  # a mission download has completed (empty or not)
        self._gain_ids = _GainIds()
        self._sync = ThreadPoolExecutor(1, thread_name_prefix=f"sync-{sysid}")
        self._respond = ThreadPoolExecutor(1, thread_name_prefix=f"respond-{sysid}")
        self._report = ThreadPoolExecutor(1, thread_name_prefix=f"report-{sysid}")
        # One channel per reading thread: a reader drops what it does not wait for, so two
        # threads on one channel would eat each other's replies.
        self._telemetry = router.subscribe()  # the telemetry thread
        self._transfers = router.subscribe()  # the sync thread: missions, rates, params
        self._params = ParamClient(self._transfers, sysid)
        self._gain_params = ParamClient(router.subscribe(), sysid)  # the response thread
        self._thread = threading.Thread(target=self._run, name=f"telemetry-{sysid}", daemon=True)
        self.assessed = threading.Event()  # set after each stored assessment (tests, demo)

    @property
    def armed(self) -> bool:
        return self._armed

    def position_wgs84(self) -> tuple[float, float, float] | None:
        """Latitude, longitude (deg) and altitude (m) of the last LOCAL_POSITION_NED."""
        if self._home_frame is None or self.kinematics.time_s == 0.0:
            return None
        lat, lon, alt = self._home_frame.to_wgs84(*self.kinematics.position_ned_m)
        return float(lat), float(lon), float(alt)

    # -- lifecycle ------------------------------------------------------------------------
    def start(self) -> VehicleSession:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._respond.shutdown(wait=True)
        if self.responder is not None:
            try:
                self.responder.drain(timeout_s=10.0)  # let a late online upload finish
            except TimeoutError:
                log.warning("vehicle %d: a late online solve was still running", self.sysid)
        self._report.shutdown(wait=True)  # reports of verified responses are records too
        self._sync.shutdown(wait=True, cancel_futures=True)
        if self.flight_id is not None:
            self.store.end_flight(self.flight_id)
            self.flight_id = None

    def _run(self) -> None:
        while not self._stop.is_set():
            for message in self._telemetry.poll(0.1):
                if message.sysid == self.sysid and self._from_vehicle(message):
                    self._safely(self._handle, message)
            self._safely(self._tick)

    def _from_vehicle(self, message: Message) -> bool:
        """Only frames from the vehicle's address count: another sender using its system id
        (a spoofer on the link's port) must never trigger a response."""
        remote = self.router.endpoint.remote
        return message.peer is None or remote is None or message.peer == remote

    def _safely(self, action: Callable[..., None], *args: Any) -> None:
        # One bad message or store hiccup must not end the vehicle's telemetry thread.
        try:
            action(*args)
        except Exception:
            log.exception("vehicle %d: %s failed", self.sysid, getattr(action, "__name__", action))

    # -- telemetry ------------------------------------------------------------------------
    def _handle(self, message: Message) -> None:
        now_s = self.clock()
        handler = _HANDLERS.get(message.name)
        if handler is not None:
            handler(self, message, now_s)
        sample = sample_from_message(message, now_s)
        if sample is not None:
            for change in self.detector.feed(sample):
                self._on_hazard(change)

    def _heartbeat(self, message: Message, now_s: float) -> None:
        self._last_heartbeat_s = now_s
        if not self.connected:
            self.connected = True
            self._event(EventKind.CONNECTED)
            self._sync.submit(self._safely, self._request_rates)
            self._schedule_sync()
        self.custom_mode = int(message["custom_mode"])
        armed = is_armed(message)
        if armed and not self._armed:
            flight = self.store.start_flight(self.vehicle_id, mission_id=self.mission_record_id)
            self.flight_id = flight.id
        elif self._armed and not armed and self.flight_id is not None:
            self.store.end_flight(self.flight_id)
            self.flight_id = None
        self._armed = armed

    def _home_position(self, message: Message, _now_s: float) -> None:
        decoded = home_position(message)
        try:
            home = Home(decoded.latitude_deg, decoded.longitude_deg, decoded.altitude_m)
        except MissionError as error:  # the vehicle's data, not our bug: one line, no trace
            log.warning("vehicle %d: HOME_POSITION ignored: %s", self.sysid, error)
            return
        if home != self.home:
            self.home = home
            # Building the transformers takes tens of ms: once per home, not per hazard.
            self._home_frame = LocalFrame(home.latitude_deg, home.longitude_deg, home.altitude_m)
            self._schedule_sync()

    def _local_position(self, message: Message, now_s: float) -> None:
        decoded = local_position(message)
        self.kinematics = _Kinematics(
            now_s, np.array(decoded.position_ned_m), np.array(decoded.velocity_ned_m_s)
        )

    def _mission_current(self, message: Message, _now_s: float) -> None:
        # PX4's mission checksum notices a replaced mission of the same length, armed or not;
        # the item count is all an autopilot without it offers.
        key = (int(message["total"]), int(message.get("mission_id", 0)))
        if key != self._mission_key:
            self._mission_key = key
            self._schedule_sync()

    def _command_long(self, message: Message, _now_s: float) -> None:
        if (
            int(message["command"]) != Command.ARM_AUTHORIZATION_REQUEST
            or int(message["target_system"]) != self.gcs_sysid
            or not self.may_command()
        ):
            return
        sha = None if self.mission is None else self.mission.digest()
        assessment = self.assessment
        decision = arm_decision(
            mission_sha256=sha,
            assessed_sha256=None if assessment is None else assessment.mission_sha256,
            risk=None if assessment is None else assessment.risk,
            threshold=self.arm_threshold,
            assessment_pending=self.assessing,
            rejected_for=None if assessment is None else assessment.verdict_reason,
        )
        # Persist the decision before the vehicle can act on it: the record leads the deed.
        kind = EventKind.ARM_GRANTED if decision.granted else EventKind.ARM_DENIED
        self._event(kind, reason=int(decision.reason), message=decision.message, sha256=sha)
        send_command_ack(
            self.router,
            message,
            Result.ACCEPTED if decision.granted else Result.DENIED,
            progress=int(decision.reason),
            result_param2=int(self.config.arm_validity_s) if decision.granted else 0,
        )

    def _tick(self) -> None:
        now_s = self.clock()
        if self.connected and now_s - self._last_heartbeat_s > self.config.heartbeat_timeout_s:
            self.connected = False
            self._event(EventKind.DISCONNECTED, silent_s=now_s - self._last_heartbeat_s)
        if self.connected and not self._armed and now_s >= self._next_poll_s:
            self._schedule_sync()
        self._answer_unanswered(now_s)

    def _request_rates(self) -> None:
        """SET_MESSAGE_INTERVAL for the messages the hazard detector reads."""
        if not self.may_command():
            return  # the leaseholder asks; we take the vehicle's current rates
        interval_us = 1e6 / self.config.hazard_message_rate_hz
        commands = CommandClient(self._transfers, self.sysid)
        for name in HAZARD_MESSAGES:
            try:
                ack = commands.long(Command.SET_MESSAGE_INTERVAL, message_id(name), interval_us)
            except LinkError as error:
                log.warning("vehicle %d: no answer to SET_MESSAGE_INTERVAL: %s", self.sysid, error)
                return
            if not ack.accepted:
                log.warning("vehicle %d refused %s at %.0f Hz", self.sysid, name,
                            self.config.hazard_message_rate_hz)  # fmt: skip

    # -- mission sync and assessment ------------------------------------------------------
    def _schedule_sync(self) -> None:
        self._next_poll_s = self.clock() + self.config.mission_poll_s
        if self.home is not None and not self._stop.is_set():
            self._sync.submit(self._safely, self._sync_mission)

    def reassess(self) -> None:
        """Download and assess the current mission again, even if it has not changed."""
        if not self._stop.is_set():
            self._sync.submit(self._safely, self._sync_mission, True)

    def _sync_mission(self, force: bool = False) -> None:
        try:
            self._download_and_assess(force)
        finally:
            self._answer_pending()

    def _answer_pending(self) -> None:
        """Hazards detected while no responder existed, answered once one does (or once the
        mission is known to have none)."""
        with self._pending_lock:
            if self.responder is None and (self.assessing or not self._mission_synced):
                return
            pending, self._pending = list(self._pending.values()), {}
        for change in pending:
            self._on_hazard(change)

    def _synced(self, *, assessing: bool = False) -> None:
        with self._pending_lock:  # one step, so a hazard is never between queue and answer
            self._mission_synced, self.assessing = True, assessing

    def _download_and_assess(self, force: bool) -> None:
        if self.home is None:
            return
        try:
            items = MissionClient(self._transfers, self.sysid).download()
            speed = float(self._params.get("MPC_XY_CRUISE").value)
        except LinkError as error:
            self._event(EventKind.FAILED, stage="mission download", error=str(error))
            return
        fence, rally = self._download_fence_and_rally()
        if not items:
            self.mission, self.assessment, self.responder = None, None, None
            self._synced()
            return
        try:
            mission = mission_from_link_items(items, self.home, cruise_speed_m_s=speed)
        except MissionError as error:  # e.g. beyond the mission limits: the vehicle's data
            self._event(EventKind.FAILED, stage="mission", error=str(error))
            self._synced()
            return
        same = self.mission is not None and mission.digest() == self.mission.digest()
        if not force and same and (fence, rally) == (self.fence, self.rally):
            self._synced()
            return
        self.mission, self.fence, self.rally = mission, fence, rally
        self._synced(assessing=True)
        try:
            self._assess(mission)
        finally:
            self.assessing = False

    def _download_fence_and_rally(self) -> tuple[tuple[FenceZone, ...], tuple[RallyPoint, ...]]:
        """The vehicle's geofence and rally points (none if it keeps none or will not say)."""
        client = MissionClient(self._transfers, self.sysid)
        try:
            fence = tuple(decode_fence(client.download(MissionType.FENCE)))
            rally = tuple(decode_rally(client.download(MissionType.RALLY)))
        except (LinkError, FenceDecodeError) as error:
            self._event(EventKind.FAILED, stage="fence download", error=str(error))
            return (), ()
        return fence, rally

    def _rally_ned_m(self) -> list[np.ndarray]:
        """The rally points in the map's frame (north, east, on the ground)."""
        return [self.frame.to_ned(p.lat_deg, p.lon_deg)[:2] for p in self.rally]

    def _assess(self, mission: Mission) -> None:
        content = format_plan(mission)
        record = self.store.add_mission(content, name=f"vehicle {self.sysid}")
        self.mission_record_id = record.id
        if self.flight_id is not None:  # armed before the mission was known (a restart)
            self.store.set_flight_mission(self.flight_id, record.id)
        self._event(EventKind.MISSION_CHANGED, mission_id=record.id, sha256=mission.digest())
        stored = stored_offline_sets(self.store, record.id, self.config.assessment, self.map.name)
        if stored:  # assessed before (a restart): answer with those sets while assessing again
            log.info("vehicle %d: stored %s sets fly until the assessment ends", self.sysid,
                     ", ".join(c.value for c in stored))  # fmt: skip
            self._respond_with(mission, stored)
            self._answer_pending()
        config = self.config.assessment
        try:
            assessment = self._assessed(mission)
        except (QueueFullError, PoolClosedError) as error:  # not the mission's: the next poll
            # (or the next start) tries again
            self.mission = self.assessment = None
            self._event(EventKind.FAILED, stage="assessment", error=str(error))
            return
        except (MissionError, ValueError) as error:
            self.assessment = None
            self._event(EventKind.FAILED, stage="assessment", error=str(error))
            return
        saved = save_assessment(
            self.store,
            assessment,
            content,
            name=f"vehicle {self.sysid}",
            vehicle_id=self.vehicle_id,
        )
        verified = {
            g.cause: g.K
            for g in assessment.gain_sets
            if g.outcome == config.primary_outcome and g.verified
        }
        self._respond_with(mission, verified)
        self.assessment = assessment
        self._event(
            EventKind.ASSESSED,
            assessment_id=saved.assessment.id,
            verdict=assessment.verdict.value,
            risk=assessment.risk,
            threshold=config.threshold,
            fence_breaches=len(assessment.fence_breaches or ()) if self.fence else None,
        )
        self.assessed.set()
        # After the figures: drawing takes a while, and the API's links need it only later.
        save_artifacts_of(
            self.store,
            saved.assessment.id,
            assessment_artifacts(assessment, self.map, self.render_png),
        )

    def _assessed(self, mission: Mission) -> MissionAssessment:
        """The mission's assessment, computed in the worker pool behind hazard responses
        (in a worker process, on the map it holds: the map is not shipped), with the fence
        downloaded with it."""
        config = self.config.assessment
        if self.work.in_processes:
            job = self.work.submit(
                Priority.ASSESSMENT, assess_on_worker_map, mission, config, self.fence
            )
        else:
            assess = functools.partial(
                assess_mission, config=config, map_name=self.map.name, fence=self.fence
            )
            job = self.work.submit(Priority.ASSESSMENT, assess, mission, self.map.maps, self.frame)
        return job.result()

    def _respond_with(self, mission: Mission, verified: dict[Cause, np.ndarray]) -> None:
        """Answer hazards on ``mission`` with these verified offline sets from now on."""
        config = self.config.assessment
        self.planner = OnlinePlanner(
            mission, self.map.maps, self.frame, config=config, offline_sets=verified,
            solver=self.solver, solves_in_workers=self.work.in_processes,
        )  # fmt: skip
        # Without a verified offline set the cause's reference LQR (under city, kept within the
        # rotors' limits) is the fallback: stable under the cause's dynamics, though not
        # risk-bounded; the stored assessment says which cause has a verified set.
        fallback = {cause: verified.get(cause, K) for cause, K in self.planner.K_lqr.items()}
        claims = {cause: Claim.MEETS_THRESHOLDS for cause in verified}
        # Reports (seconds of numerics) in a worker process too, on its copy of this planner.
        reports = (
            functools.partial(self._report_on_worker, mission, verified, self._rally_ned_m())
            if self.work.in_processes
            else None
        )
        self.responder = self._responder(self.planner, fallback, claims, reports)

    def _report_on_worker(
        self,
        mission: Mission,
        verified: dict[Cause, np.ndarray],
        rally_ned_m: list[np.ndarray],
        cause: Cause,
        gains: tuple[np.ndarray, np.ndarray],
        state: VehicleState,
    ) -> RiskReport:
        job = self.work.submit(
            Priority.REPORT, report_on_worker, mission, verified, rally_ned_m, cause, gains, state
        )
        return job.result()

    def _responder(
        self,
        planner: OnlinePlanner,
        offline: dict[Cause, np.ndarray],
        claims: dict[Cause, Claim],
        reports: Reports | None,
    ) -> HazardResponder:
        self._gain_ids.after(int(self._params.get(GAIN_ID_PARAM).value))
        return HazardResponder(
            planner=planner,
            offline_gains=offline,
            offline_claims=claims,
            upload=self._upload_gains,
            store=self.store,
            executor=self.work.executor(Priority.RESPONSE),
            gain_ids=self._gain_ids,
            vehicle_id=self.vehicle_id,
            flight_id=self.flight_id,
            deadline_s=self.config.response_deadline_s,
            reporter=self._report,
            contingencies=functools.partial(
                planner_contingencies, planner, rally_ned_m=self._rally_ned_m()
            ),
            reports=reports,
            clock=self.clock,
        )

    def _upload_gains(self, K: np.ndarray, gain_id: int) -> GainUploadResult:
        if not self.may_command():  # the lease went between the decision and the upload
            return GainUploadResult(
                GainStatus.FAILED, gain_id, None, "not sent: another replica holds the lease", 0.0
            )
        return upload_gain_set(self._gain_params, K, gain_id)

    # -- hazards --------------------------------------------------------------------------
    def _on_hazard(self, change: HazardChange) -> None:
        if not change.detected:
            log.info("vehicle %d: %s cleared (%s)", self.sysid, change.cause, change.signal)
            with self._pending_lock:
                self._pending.pop(change.cause, None)
            return
        if not self.may_command():
            log.info("vehicle %d: %s seen; the leaseholder responds", self.sysid, change.cause)
            self._unanswered.add(change.cause)
            return
        responder, planner = self.responder, self.planner
        if responder is None or planner is None:
            with self._pending_lock:
                waiting = self.assessing or not self._mission_synced
                if waiting:  # answered as soon as the mission is assessed (_answer_pending)
                    self._pending[change.cause] = change
            if waiting:
                log.info("vehicle %d: %s queued until its mission is assessed", self.sysid,
                         change.cause.value)  # fmt: skip
                return
            self._event(EventKind.HAZARD_DETECTED, cause=change.cause.value, signal=change.signal)
            self._event(EventKind.FAILED, stage="response", error="no assessed mission")
            return
        responder.flight_id = self.flight_id
        # Snapshot now, compute in the response thread: telemetry must not wait for geodesy.
        kinematics, wind = self.kinematics, self.detector.wind_ned_m_s
        self.responses.begin()  # from detection: the API gives way until the upload is done
        try:
            self._respond.submit(self._safely, self._respond_to, responder, planner, change,
                                 kinematics, wind)  # fmt: skip
        except RuntimeError:  # the session is stopping: no response will run
            self.responses.end()
            raise

    def on_lease(self, held: bool) -> None:
        """This replica took (or lost) the vehicle's lease: carry on where the last holder
        stopped, answering any hazard already present (on the telemetry thread's next tick)."""
        self._event(EventKind.LEASE_TAKEN if held else EventKind.LEASE_LOST)
        if held and not self._stop.is_set():
            self._sync.submit(self._safely, self._request_rates)
            self._respond.submit(self._safely, self._continue_gain_ids)
            self._took_command.set()

    def _continue_gain_ids(self) -> None:
        if self.responder is not None:  # the last holder may have flown ids since we assessed
            self._gain_ids.after(int(self._gain_params.get(GAIN_ID_PARAM).value))

    def _answer_unanswered(self, now_s: float) -> None:
        """Hazards seen while another replica commanded (or while our lease was short), once
        we command: the last holder may not have answered them."""
        if self._took_command.is_set():
            self._took_command.clear()
            self._unanswered |= self.detector.active
        if self._unanswered and self.may_command():
            causes, self._unanswered = self._unanswered & self.detector.active, set()
            for cause in sorted(causes):
                self._on_hazard(HazardChange(cause, True, now_s, "present on taking command"))

    def _respond_to(
        self,
        responder: HazardResponder,
        planner: OnlinePlanner,
        change: HazardChange,
        kinematics: _Kinematics,
        wind: tuple[float, float] | None,
    ) -> None:
        try:
            responder.respond(change, self._vehicle_state(planner, kinematics, wind))
        finally:
            self.responses.end()

    def _vehicle_state(
        self,
        planner: OnlinePlanner,
        kinematics: _Kinematics,
        wind: tuple[float, float] | None,
    ) -> VehicleState:
        """Mission time and tracking error from a LOCAL_POSITION_NED (in the map's frame)."""
        error = np.zeros(N_STATES)
        time_s = 0.0
        local = self._home_frame
        if local is not None:
            position = self.frame.to_ned(*local.to_wgs84(*kinematics.position_ned_m))
            time_s = planner.locate(position)
            error[:3] = position - planner.reference_at(time_s)
        return VehicleState(time_s, error, wind)

    # -- operator commands ----------------------------------------------------------------
    def command_contingency(self, action: Action) -> CommandedContingency:
        """Command ``action`` now (an operator's choice from the ``contingencies`` ranking).

        A divert goes to the spot of the latest ranking, at the current altitude.  The vehicle
        keeps its own failsafes; what it answers is recorded and returned.  Raises
        :class:`ContingencyError` when nothing was sent (no lease, nothing to divert to) or
        the vehicle did not answer.
        """
        if not self.may_command():
            raise ContingencyError("another replica holds this vehicle's lease")
        target = self._divert_target() if action is Action.DIVERT else None
        command, params = contingency_command(action, target)
        channel = self.router.subscribe()
        try:
            ack = CommandClient(channel, self.sysid, timeout_s=1.0).long(command, *params)
        except LinkError as error:
            self._event(EventKind.CONTINGENCY_COMMANDED, action=action.value, command=command,
                        accepted=False, error=str(error))  # fmt: skip
            raise ContingencyError(f"the vehicle did not answer: {error}") from error
        finally:
            self.router.unsubscribe(channel)
        self._event(EventKind.CONTINGENCY_COMMANDED, action=action.value, command=command,
                    result=ack.result, accepted=ack.accepted, target_wgs84=target)  # fmt: skip
        return CommandedContingency(action, command, ack.result, ack.accepted)

    def _divert_target(self) -> tuple[float, float, float]:
        latest = self.store.events(vehicle_id=self.vehicle_id, kinds=[EventKind.CONTINGENCIES])
        if not latest:
            raise ContingencyError("no contingency ranking yet: nothing to divert to")
        divert = next(o for o in latest[-1].details["ranking"] if o["action"] == Action.DIVERT)
        north, east, _ = divert["target_ned_m"]
        altitude = self.kinematics.position_ned_m[2]
        lat, lon, _ = self.frame.to_wgs84(north, east)
        home_alt = self.home.altitude_m if self.home is not None else self.frame.alt_m
        return float(lat), float(lon), float(home_alt - altitude)

    # -- helpers --------------------------------------------------------------------------
    def _event(self, kind: EventKind, **details: Any) -> None:
        self.store.record_event(
            kind,
            vehicle_id=self.vehicle_id,
            flight_id=self.flight_id,
            monotonic_s=self.clock(),
            details=details,
        )


_HANDLERS: dict[str, Callable[[VehicleSession, Message, float], None]] = {
    "HEARTBEAT": VehicleSession._heartbeat,
    "HOME_POSITION": VehicleSession._home_position,
    "LOCAL_POSITION_NED": VehicleSession._local_position,
    "MISSION_CURRENT": VehicleSession._mission_current,
    "COMMAND_LONG": VehicleSession._command_long,
}

"""Assessments submitted from outside (the REST API): checked at once, run in a worker process.

:meth:`AssessmentQueue.submit` parses the mission and the options in the caller's thread (a
bad file is refused before anything is stored), stores the mission and a *queued* assessment,
and hands the solve to a process pool: solves never hold the GIL of the link and HTTP threads.
The solve is handed to the pool first: a full worker queue refuses the submission
(:class:`~prreach_gcs.service.workers.QueueFullError`, the API's 503) with nothing stored.
A dispatcher thread per worker marks the assessment running, waits for the process and stores
the result (figures, gain sets, GeoJSON and plot) or the error.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any, TypeVar

from prreach_gcs.domain import HazardModelName
from prreach_gcs.maps.registry import NamedMap, load_map
from prreach_gcs.mission import (
    DEFAULT_CRUISE_SPEED_M_S,
    Mission,
    MissionError,
    MissionFormatError,
    parse_plan,
    parse_wpl,
)
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, assess_mission
from prreach_gcs.service.errors import BadInputError, BusyError
from prreach_gcs.service.fence_check import plan_fence
from prreach_gcs.service.geometry import Artifacts, PngRenderer, assessment_artifacts
from prreach_gcs.service.records import complete_submission
from prreach_gcs.service.workers import DEFAULT_MAX_QUEUED, Priority, WorkPool
from prreach_gcs.store import Assessment, AssessmentStatus, Store
from prreach_gcs.store.submissions import queue_assessment, set_assessment_status

__all__ = [
    "API_MAPS",
    "AssessmentQueue",
    "AssessmentRequest",
    "SubmissionError",
    "load_api_map",
    "make_request",
    "parse_request",
    "request_options",
    "run_assessment",
    "stored_request",
]

log = logging.getLogger(__name__)
T = TypeVar("T")

API_MAPS = ("default", "philadelphia")  # named maps with a geographic frame (no file paths)
FILE_FORMATS = ("plan", "wpl")


class SubmissionError(BadInputError):
    """A submission cannot be assessed.  ``str()`` is the whole one-line message; ``file``,
    ``item`` and ``field`` say where, ``reason`` what."""

    def __init__(
        self,
        reason: str,
        *,
        file: str | None = None,
        item: int | None = None,
        field: str | None = None,
        message: str | None = None,
    ) -> None:
        super().__init__(message or (reason if file is None else f"{file}: {reason}"))
        self.reason, self.file, self.item, self.field = reason, file, item, field


@dataclass(frozen=True)
class AssessmentRequest:
    """A mission file's text and the options of ``prreach-gcs assess`` it is assessed with."""

    content: str
    file_format: str  # "plan" (QGroundControl JSON) or "wpl" (QGC WPL 110)
    name: str
    map_name: str = "default"
    config: AssessmentConfig = field(default_factory=AssessmentConfig)
    cruise_speed_m_s: float = DEFAULT_CRUISE_SPEED_M_S


def make_request(
    content: str,
    *,
    file_format: str,
    name: str,
    map_name: str,
    threshold: float | None = None,
    loss_rate_per_h: float | None = None,
    hazard_model: HazardModelName | None = None,
) -> AssessmentRequest:
    """A checked request (:class:`SubmissionError` for bad options or a bad mission file)."""
    if file_format not in FILE_FORMATS:
        raise SubmissionError(f"file format {file_format!r}: expected plan or wpl", file=name)
    if map_name not in API_MAPS:
        raise SubmissionError(f"unknown map {map_name!r}: use one of {', '.join(API_MAPS)}")
    defaults = AssessmentConfig()
    try:
        config = replace(
            defaults,
            threshold=defaults.threshold if threshold is None else threshold,
            loss_of_control_per_h=(
                defaults.loss_of_control_per_h if loss_rate_per_h is None else loss_rate_per_h
            ),
            hazard_model=defaults.hazard_model if hazard_model is None else hazard_model,
        )
    except ValueError as error:
        raise SubmissionError(str(error)) from error
    request = AssessmentRequest(content, file_format, name, map_name, config)
    parse_request(request)
    return request


def parse_request(request: AssessmentRequest) -> Mission:
    try:
        if request.file_format == "wpl":
            return parse_wpl(
                request.content, source=request.name, cruise_speed_m_s=request.cruise_speed_m_s
            )
        return parse_plan(request.content, source=request.name)
    except MissionFormatError as error:
        raise SubmissionError(
            error.reason, file=error.source, item=error.item, field=error.field, message=str(error)
        ) from error
    except MissionError as error:
        raise SubmissionError(str(error), file=request.name) from error


def request_options(request: AssessmentRequest) -> dict[str, Any]:
    """What a stored submission needs beside its mission to be assessed again."""
    return {
        "map": request.map_name,
        "loss_of_control_per_h": request.config.loss_of_control_per_h,
        "hazard_model": request.config.hazard_model,
        "cruise_speed_m_s": request.cruise_speed_m_s,
    }


def stored_request(
    content: str, file_format: str, name: str, record: Assessment
) -> AssessmentRequest:
    """The request of stored submission ``record`` (its mission's ``content``)."""
    options = record.options or {}
    defaults = AssessmentConfig()
    config = replace(
        defaults,
        threshold=record.threshold,
        loss_of_control_per_h=options.get("loss_of_control_per_h", defaults.loss_of_control_per_h),
        # Submissions stored before the option existed were all assessed under "uniform".
        hazard_model=options.get("hazard_model", "uniform"),
    )
    speed = options.get("cruise_speed_m_s", DEFAULT_CRUISE_SPEED_M_S)
    return AssessmentRequest(
        content, file_format, name, options.get("map", "default"), config, speed
    )


@functools.cache
def load_api_map(name: str) -> NamedMap:
    return load_map(name)  # once per worker process


def run_assessment(
    request: AssessmentRequest, render_png: PngRenderer | None
) -> tuple[MissionAssessment, Artifacts]:
    """The whole assessment of ``request`` (what ``prreach-gcs assess`` computes), with its
    GeoJSON and plot; runs in a worker process (``render_png`` must pickle: a module-level
    function)."""
    named = load_api_map(request.map_name)
    if named.frame is None:
        raise SubmissionError(f"map {request.map_name!r} has no geographic frame")
    mission = parse_request(request)
    # A .plan may carry its geofence (QGroundControl's).
    fence = plan_fence(request.content) if request.file_format == "plan" else []
    assessment = assess_mission(
        mission, named.maps, named.frame, config=request.config, map_name=named.name, fence=fence
    )
    return assessment, assessment_artifacts(assessment, named, render_png)


class AssessmentQueue:
    """Runs submissions on ``pool`` (else ``workers`` processes of its own, at most
    ``max_queued`` waiting); :meth:`close` fails what never ran.  ``render_png`` draws each
    assessment's plot (none stored without it)."""

    def __init__(
        self,
        store: Store,
        *,
        render_png: PngRenderer | None = None,
        workers: int = 1,
        pool: Executor | None = None,
        worker: str | None = None,
        max_queued: int = DEFAULT_MAX_QUEUED,
    ) -> None:
        self.store, self.render_png = store, render_png
        self.worker = worker  # this replica, as the submissions it runs name it
        self._own_pool: WorkPool | None = None
        if pool is None:
            self._own_pool = _process_pool(workers, max_queued)
            pool = self._own_pool.executor(Priority.ASSESSMENT)
        self._pool = pool
        self._dispatch = ThreadPoolExecutor(workers, thread_name_prefix="assess")
        self._pending: set[int] = set()
        self._closed = False
        self._lock = threading.Lock()  # the store writes of results, and closing

    def submit(self, request: AssessmentRequest, *, operator: str | None) -> Assessment:
        """Queue the solve of ``request``, then store its mission and a queued assessment.

        A full (or closed) worker queue raises its
        :class:`~prreach_gcs.service.errors.BusyError` before anything is stored."""
        parse_request(request)
        solve = self._solve(request)
        try:
            mission = self.store.add_mission(
                request.content, file_format=request.file_format, name=request.name
            )
            record = queue_assessment(
                self.store,
                mission.id,
                threshold=request.config.threshold,
                operator=operator,
                worker=self.worker,
                options=request_options(request),
            )
        except BaseException:
            solve.cancel()  # not stored: nobody would hear of its result
            raise
        self._follow(record.id, solve)
        return record

    def resume(self, assessment_id: int, request: AssessmentRequest) -> None:
        """Queue the solve of stored submission ``assessment_id`` (taken over from a dead
        replica); a full or closed worker queue fails it (it is stored already: its owner
        hears)."""
        try:
            solve = self._solve(request)
        except BusyError as error:
            self._write(set_assessment_status, assessment_id, AssessmentStatus.FAILED,
                        error=str(error))  # fmt: skip
            return
        self._follow(assessment_id, solve)

    def _solve(self, request: AssessmentRequest) -> Future[tuple[MissionAssessment, Artifacts]]:
        return self._pool.submit(run_assessment, request, self.render_png)

    def _follow(
        self, assessment_id: int, solve: Future[tuple[MissionAssessment, Artifacts]]
    ) -> None:
        with self._lock:
            self._pending.add(assessment_id)
        self._dispatch.submit(self._run, assessment_id, solve)

    def run(self, fn: Callable[..., T], *args: Any) -> Future[T]:
        """``fn(*args)`` in the worker pool (``fn`` must pickle: a module-level function)."""
        return self._pool.submit(fn, *args)

    def _run(self, assessment_id: int, solve: Future[tuple[MissionAssessment, Artifacts]]) -> None:
        self._write(set_assessment_status, assessment_id, AssessmentStatus.RUNNING)
        try:
            assessment, artifacts = solve.result()
        except Exception as error:  # any failure is the submission's outcome, not a crash
            log.warning("assessment %d failed: %s", assessment_id, error)
            self._write(set_assessment_status, assessment_id, AssessmentStatus.FAILED,
                        error=_describe(error), final=True)  # fmt: skip
            return
        self._write(complete_submission, assessment_id, assessment, artifacts, final=True)

    def _write(
        self, write: Callable[..., Any], assessment_id: int, *args: Any, final: bool = False,
        **kwargs: Any,
    ) -> None:  # fmt: skip
        """``write(store, assessment_id, ...)`` unless closed: nothing lands after :meth:`close`."""
        with self._lock:
            if self._closed:
                return
            write(self.store, assessment_id, *args, **kwargs)
            if final:
                self._pending.discard(assessment_id)

    def close(self) -> None:
        """Stop taking work; what is still queued or running is marked failed."""
        with self._lock:
            self._closed = True
            unfinished = sorted(self._pending)
            for assessment_id in unfinished:
                set_assessment_status(
                    self.store,
                    assessment_id,
                    AssessmentStatus.FAILED,
                    error="the service stopped before this assessment finished; submit it again",
                )
        self._dispatch.shutdown(wait=False, cancel_futures=True)
        if self._own_pool is not None:
            self._own_pool.close()


def _process_pool(workers: int, max_queued: int) -> WorkPool:
    """A bounded pool of ``workers`` spawned processes: spawn, not fork, since the service
    process has link and HTTP threads a fork would copy mid-flight."""
    context = multiprocessing.get_context("spawn")

    def stop(executor: Executor) -> None:
        executor.shutdown(wait=False, cancel_futures=True)

    return WorkPool(
        lambda: ProcessPoolExecutor(workers, mp_context=context),
        workers,
        max_queued=max_queued,
        reserved=0,  # no hazard responses here: every worker runs submissions
        stop=stop,
    )


def _describe(error: BaseException) -> str:
    text = str(error) or type(error).__name__
    return text if isinstance(error, ValueError) else f"{type(error).__name__}: {text}"

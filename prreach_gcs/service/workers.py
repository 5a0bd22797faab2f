"""The service's worker pool: bounded, hazard responses first, solves out of the service's GIL.

One :class:`WorkPool` serves every vehicle and the API.  Work waits in a priority queue in
front of the executor and is handed to it only when a worker is free, so a hazard response
queued behind any number of assessments runs next (then the rest-of-flight reports, then
assessments); and background work never takes the last ``reserved`` workers, so a response
never waits for an assessment to finish.  The queue is bounded: past ``max_queued`` waiting
jobs :meth:`WorkPool.submit` refuses (:class:`QueueFullError`) instead of growing.

:func:`process_pool` runs the work in worker processes forked from a fork server, started
and warmed at once (imports, the map, the online solver: :func:`prepare_worker`), so a solve
ships only its onset request (~2 kB) and returns gains with their evidence (~9 kB), and no
solve holds the GIL of the link, upload and HTTP threads.  The workers run at a lower CPU
priority than the service.  A broken pool (a worker killed) is replaced.
:meth:`WorkPool.close` fails what is queued or running (its waiters return at once) and ends
the processes at once; a worker also leaves when the service does.
"""

from __future__ import annotations

import contextlib
import functools
import heapq
import itertools
import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import (
    BrokenExecutor,
    CancelledError,
    Executor,
    Future,
    InvalidStateError,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
)
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, TypeVar

import numpy as np

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.link.fence import FenceZone
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.mission import Mission
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, assess_mission
from prreach_gcs.service.contingencies import planner_contingencies
from prreach_gcs.service.errors import BusyError
from prreach_gcs.service.online import OnlinePlanner, install_solver, worker_solver
from prreach_gcs.service.rest_of_flight import RiskReport, VehicleState, rest_of_flight

__all__ = [
    "DEFAULT_MAX_QUEUED",
    "PoolClosedError",
    "Priority",
    "QueueFullError",
    "WorkPool",
    "assess_on_worker_map",
    "prepare_worker",
    "process_pool",
    "report_on_worker",
    "thread_pool",
]

log = logging.getLogger(__name__)

T = TypeVar("T")

DEFAULT_MAX_QUEUED = 64  # jobs waiting for a worker; a hazard per vehicle fits many times over
PARENT_POLL_S = 0.5  # how often a worker checks that the service is still there


class Priority(IntEnum):
    """Lower runs first."""

    RESPONSE = 0  # an online solve for a detected hazard
    REPORT = 1  # the rest-of-flight report after a response (risk-to-go, contingencies)
    ASSESSMENT = 2  # a mission assessment (a vehicle's, or one submitted to the API)


class QueueFullError(BusyError):
    """The pool's queue is full: the job was refused, not queued."""


class PoolClosedError(BusyError):
    """The pool was closed (the service is stopping) before the job ran or finished."""


@dataclass(order=True)
class _Job:
    priority: int
    sequence: int  # first come, first served within a priority
    call: Callable[[], Any] = field(compare=False)  # picklable, for worker processes
    result: Future[Any] = field(compare=False)


class WorkPool:
    """A bounded priority queue in front of an executor (``workers`` jobs at once).

    ``start`` makes the executor, again when one breaks (a worker process killed, say by the
    kernel's OOM killer: its jobs fail, the next ones run on new workers); ``stop`` ends one.
    """

    def __init__(
        self,
        start: Callable[[], Executor],
        workers: int,
        *,
        max_queued: int = DEFAULT_MAX_QUEUED,
        reserved: int = 1,
        in_processes: bool = False,
        stop: Callable[[Executor], None] | None = None,
    ) -> None:
        if workers < 1 or max_queued < 1:
            raise ValueError(f"workers and max_queued must be >= 1, got {workers}, {max_queued}")
        self.workers, self.max_queued = workers, max_queued
        # Assessments and reports take seconds: they leave ``reserved`` workers to responses.
        self.background_slots = max(1, workers - reserved)
        self._start, self._stop = start, stop
        self._executor = start()
        # Jobs then run in worker processes prepared by :func:`prepare_worker`.
        self.in_processes = in_processes
        self._queue: list[_Job] = []
        self._sequence = itertools.count()
        self._running: dict[Future[Any], tuple[Priority, Future[Any]]] = {}  # inner: outer
        self._closed = False
        self._lock = threading.Lock()

    def submit(self, priority: Priority, fn: Callable[..., T], /, *args: Any) -> Future[T]:
        """Queue ``fn(*args)`` (picklable, for worker processes); :class:`QueueFullError`
        when ``max_queued`` jobs are already waiting."""
        result: Future[T] = Future()
        with self._lock:
            if self._closed:
                raise PoolClosedError("the worker pool is closed: the service is stopping")
            if len(self._queue) >= self.max_queued:
                raise QueueFullError(
                    f"the worker queue is full ({self.max_queued} jobs waiting); try again later"
                )
            job = _Job(priority, next(self._sequence), functools.partial(fn, *args), result)
            heapq.heappush(self._queue, job)
        self._dispatch()
        return result

    def executor(self, priority: Priority) -> Executor:
        """An :class:`~concurrent.futures.Executor` whose jobs queue here at ``priority``."""
        return _Lane(self, priority)

    @property
    def queued(self) -> int:
        with self._lock:
            return len(self._queue)

    def _dispatch(self) -> None:
        """Hand the first jobs in priority order to free workers."""
        while True:
            with self._lock:
                job = self._next()
                if job is None:
                    return
                if not job.result.set_running_or_notify_cancel():
                    continue  # cancelled while queued
                try:
                    inner = self._submit(job.call)
                except Exception as error:  # the job's outcome, not the dispatcher's
                    job.result.set_exception(error)
                    continue
                self._running[inner] = (Priority(job.priority), job.result)
                executor = self._executor
            inner.add_done_callback(
                lambda done, job=job, on=executor: self._finished(done, job.result, on)
            )

    def _next(self) -> _Job | None:
        if self._closed or not self._queue or len(self._running) >= self.workers:
            return None
        top = self._queue[0]
        busy = sum(p is not Priority.RESPONSE for p, _ in self._running.values())
        if top.priority != Priority.RESPONSE and busy >= self.background_slots:
            return None  # the heap's top is background work: no response is waiting
        return heapq.heappop(self._queue)

    def _submit(self, call: Callable[[], Any]) -> Future[Any]:
        try:
            return self._executor.submit(call)
        except BrokenExecutor:  # found broken before its jobs' callbacks ran
            self._replace(self._executor)
            return self._executor.submit(call)

    def _replace(self, broken: Executor) -> None:
        """A new executor for a broken one (under the lock; once per break)."""
        if self._executor is broken and not self._closed:
            log.error("a worker died: starting new workers (its jobs failed)")
            self._executor = self._start()
            if self._stop is not None:
                self._stop(broken)

    def _finished(self, inner: Future[Any], result: Future[Any], executor: Executor) -> None:
        with self._lock:
            self._running.pop(inner, None)
            if not inner.cancelled() and isinstance(inner.exception(), BrokenExecutor):
                self._replace(executor)
        try:
            if inner.cancelled():
                result.set_exception(CancelledError())
            elif (error := inner.exception()) is not None:
                result.set_exception(error)
            else:
                result.set_result(inner.result())
        except InvalidStateError:
            pass  # already failed by close()
        self._dispatch()

    def close(self) -> None:
        """Refuse new work, fail what is queued or running (its waiters return at once) and
        end the workers."""
        with self._lock:
            self._closed = True
            queued, self._queue = self._queue, []
            running = [outer for _, outer in self._running.values()]
        stopped = PoolClosedError("the service stopped before this job finished")
        for job in queued:
            if job.result.set_running_or_notify_cancel():
                job.result.set_exception(stopped)
        for outer in running:
            with contextlib.suppress(InvalidStateError):  # it may just have finished
                outer.set_exception(stopped)
        if self._stop is not None:
            self._stop(self._executor)


class _Lane(Executor):
    def __init__(self, pool: WorkPool, priority: Priority) -> None:
        self.pool, self.priority = pool, priority

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        if kwargs:
            raise TypeError("the worker pool takes positional arguments only")
        return self.pool.submit(self.priority, fn, *args)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """The pool's owner ends it (:meth:`WorkPool.close`), not a user of one lane."""


# -- worker processes -------------------------------------------------------------------

_WORKER_MAP: NamedMap | None = None  # this worker's map, from prepare_worker
_WORKER_CONFIG: AssessmentConfig | None = None
# Below the service's own threads (telemetry, uploads) and the vehicles' links on a shared
# machine: a gain upload is ~100 round trips that each wait for the CPU, a solve is not.
WORKER_NICENESS = 5
PLANNERS_KEPT = 8  # missions whose report planner a worker keeps (windows, reach operators)


def prepare_worker(named_map: NamedMap, config: AssessmentConfig, service_pid: int) -> None:
    """A worker's initializer: the map, the online solver; and leave when the service does (a
    service killed, or leaving with ``os._exit``, must not leave solvers running; the worker's
    parent is the fork server, which outlives a service killed with SIGKILL)."""
    global _WORKER_MAP, _WORKER_CONFIG
    _WORKER_MAP, _WORKER_CONFIG = named_map, config
    os.nice(WORKER_NICENESS)
    install_solver(named_map.maps, config)
    threading.Thread(target=_exit_with, args=(service_pid,), daemon=True).start()


def _exit_with(service_pid: int) -> None:
    while True:
        try:
            os.kill(service_pid, 0)  # signal 0: is it there
        except ProcessLookupError:
            os._exit(1)
        time.sleep(PARENT_POLL_S)


def assess_on_worker_map(
    mission: Mission, config: AssessmentConfig, fence: Sequence[FenceZone] = ()
) -> MissionAssessment:
    """A vehicle's mission assessment (and its ``fence`` check) on the map
    :func:`prepare_worker` installed."""
    named = _worker_map()
    return assess_mission(
        mission, named.maps, named.frame, config=config, map_name=named.name, fence=fence
    )


def report_on_worker(
    mission: Mission,
    offline_sets: dict[Cause, np.ndarray],
    rally_ned_m: list[np.ndarray],
    cause: Cause,
    gains: tuple[np.ndarray, np.ndarray],
    state: VehicleState,
) -> RiskReport:
    """The rest-of-flight report of a response (:func:`~prreach_gcs.service.rest_of_flight.
    rest_of_flight`, the vehicle's rally points among the divert spots) on this worker's map,
    with the mission's planner kept for the next."""
    planner = _report_planner(mission, offline_sets)
    ranking = functools.partial(planner_contingencies, planner, rally_ned_m=rally_ned_m)
    return rest_of_flight(planner, ranking, cause, gains, state)


_PLANNERS: dict[tuple[str, bytes], OnlinePlanner] = {}  # least recently used first


def _report_planner(mission: Mission, offline_sets: dict[Cause, np.ndarray]) -> OnlinePlanner:
    named = _worker_map()
    ordered = sorted(offline_sets.items(), key=lambda item: item[0].value)
    key = (mission.digest(), b"".join(c.value.encode() + K.tobytes() for c, K in ordered))
    planner = _PLANNERS.pop(key, None)
    if planner is None:
        planner = OnlinePlanner(
            mission, named.maps, named.frame, config=_WORKER_CONFIG, offline_sets=offline_sets,
            solver=worker_solver(),
        )  # fmt: skip
    _PLANNERS[key] = planner
    while len(_PLANNERS) > PLANNERS_KEPT:
        del _PLANNERS[next(iter(_PLANNERS))]
    return planner


def _worker_map() -> NamedMap:
    if _WORKER_MAP is None or _WORKER_MAP.frame is None:
        raise RuntimeError("no geographic map in this process: prepare_worker first")
    return _WORKER_MAP


def process_pool(
    named_map: NamedMap,
    config: AssessmentConfig,
    workers: int,
    *,
    max_queued: int = DEFAULT_MAX_QUEUED,
) -> WorkPool:
    """A :class:`WorkPool` of ``workers`` worker processes, each started and warmed now."""

    def start() -> Executor:
        # A fork server, not fork: the service process has link and HTTP threads a fork would
        # copy mid-flight.  The server is a fresh interpreter that has imported the numerics
        # once, so each worker starts in milliseconds rather than a spawned one's seconds.
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([__name__])
        executor = ProcessPoolExecutor(
            workers,
            mp_context=context,
            initializer=prepare_worker,
            initargs=(named_map, config, os.getpid()),
        )
        # One job per worker at once starts every process now (the executor starts them on
        # demand), so the first hazard finds its solver built.
        for _ in range(workers):
            executor.submit(os.getpid)
        return executor

    return WorkPool(start, workers, max_queued=max_queued, in_processes=True, stop=_end_processes)


def _end_processes(executor: Executor, timeout_s: float = 2.0) -> None:
    """Shut ``executor`` down without waiting for its jobs: a running solve or assessment is
    abandoned (killed: a worker holds nothing the service needs), never awaited."""
    processes = list((getattr(executor, "_processes", None) or {}).values())  # no public handle
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.kill()
    deadline = time.monotonic() + timeout_s
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))


def thread_pool(workers: int, *, max_queued: int = DEFAULT_MAX_QUEUED) -> WorkPool:
    """A :class:`WorkPool` of threads of this process (what the service ran before its
    worker processes; benchmarks compare the two)."""

    def start() -> Executor:
        return ThreadPoolExecutor(workers, thread_name_prefix="prr-work")

    def stop(executor: Executor) -> None:
        executor.shutdown(wait=False, cancel_futures=True)

    return WorkPool(start, workers, max_queued=max_queued, stop=stop)

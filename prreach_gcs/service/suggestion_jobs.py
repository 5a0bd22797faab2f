"""Route suggestions asked for through the API: searched in the assessment worker, kept here.

:meth:`SuggestionJobs.submit` takes a stored assessment, rebuilds the request it was made
with (its mission file, map, threshold and loss rate) and runs
:func:`~prreach_gcs.service.suggestion.suggest_mission` in the assessment queue's worker
process; the chosen variant is then assessed in full like a submission and stored as a new
assessment (with its map and plot), so the dashboard shows its report like any other.  The
job itself (status, figures, the ``.plan``) lives in this process only: after a restart the
operator asks again.  One job per assessment at a time; asking again replaces a finished one.
Bounded: at most ``max_active`` searches queued or running (and the worker queue must take
the search) or :class:`~prreach_gcs.service.errors.BusyError` (the API's 503), with nothing
kept; past ``max_kept`` jobs the oldest finished ones are forgotten.
"""

from __future__ import annotations

import json
import logging
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

from prreach_gcs.domain import Verdict
from prreach_gcs.mission import format_plan
from prreach_gcs.planning import SuggestSettings
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment
from prreach_gcs.service.errors import BusyError, ConflictError
from prreach_gcs.service.geometry import Artifacts, PngRenderer
from prreach_gcs.service.jobs import (
    API_MAPS,
    AssessmentQueue,
    AssessmentRequest,
    SubmissionError,
    load_api_map,
    parse_request,
    run_assessment,
)
from prreach_gcs.service.records import complete_submission
from prreach_gcs.service.suggestion import suggest_mission
from prreach_gcs.store import AssessmentStatus, Store
from prreach_gcs.store.submissions import queue_assessment

__all__ = ["SuggestionJob", "SuggestionJobs", "run_suggestion"]

log = logging.getLogger(__name__)

MAX_ACTIVE = 4  # searches queued or running: each takes a worker for tens of seconds
MAX_KEPT = 256  # jobs remembered, finished ones included


@dataclass
class SuggestionJob:
    """One suggestion search: ``status`` is queued, running, done or failed."""

    assessment_id: int
    corridor_m: float
    status: str = "queued"
    error: str | None = None
    result: dict[str, Any] | None = None

    @property
    def active(self) -> bool:
        return self.status in ("queued", "running")


@dataclass(frozen=True)
class SuggestionOutcome:
    """What the worker sends back: the search, the variant's file and its full assessment."""

    search: dict[str, Any]
    plan: str
    assessment: MissionAssessment
    artifacts: Artifacts = field(repr=False)


def run_suggestion(
    request: AssessmentRequest, corridor_m: float, render_png: PngRenderer | None
) -> SuggestionOutcome:
    """Search a lower-risk variant of ``request``'s mission and assess it in full (in a worker
    process, as :func:`~prreach_gcs.service.jobs.run_assessment`)."""
    named = load_api_map(request.map_name)
    if named.frame is None:
        raise SubmissionError(f"map {request.map_name!r} has no geographic frame")
    mission = parse_request(request)
    settings = SuggestSettings(corridor_m=corridor_m)
    suggestion = suggest_mission(mission, named.maps, named.frame, request.config,
                                 settings=settings)  # fmt: skip
    plan = _with_lists_of(request, format_plan(suggestion.best.mission))
    variant = replace(request, content=plan, file_format="plan", name=f"suggested {request.name}")
    assessment, artifacts = run_assessment(variant, render_png)
    return SuggestionOutcome(suggestion.to_dict(), plan, assessment, artifacts)


def _with_lists_of(request: AssessmentRequest, plan: str) -> str:
    """``plan`` with the original ``.plan``'s geofence and rally points (the route changed,
    they did not)."""
    if request.file_format != "plan":
        return plan
    original, document = json.loads(request.content), json.loads(plan)
    for key in ("geoFence", "rallyPoints"):
        if key in original:
            document[key] = original[key]
    return json.dumps(document, indent=4, allow_nan=False) + "\n"


class SuggestionJobs:
    """The suggestions of one API process, run on ``queue``'s worker pool."""

    def __init__(
        self,
        store: Store,
        queue: AssessmentQueue,
        *,
        max_active: int = MAX_ACTIVE,
        max_kept: int = MAX_KEPT,
    ) -> None:
        self.store, self.queue = store, queue
        self.max_active, self.max_kept = max_active, max_kept
        self._jobs: dict[int, SuggestionJob] = {}  # in submission order
        self._lock = threading.Lock()
        self._dispatch = ThreadPoolExecutor(1, thread_name_prefix="suggest")

    def job(self, assessment_id: int) -> SuggestionJob | None:
        with self._lock:
            return self._jobs.get(assessment_id)

    def submit(self, assessment_id: int, corridor_m: float, operator: str | None) -> SuggestionJob:
        """Queue a search for stored assessment ``assessment_id``; the variant's assessment is
        stored as ``operator``'s.

        Raises :class:`SubmissionError` when the assessment is on a map the API does not
        serve (or the corridor is bad), :class:`ConflictError` when it is not done or a
        search of it is already under way, and :class:`BusyError` when ``max_active``
        searches are under way or the worker queue is full."""
        request = self._request(assessment_id)
        try:  # a bad corridor fails here, not in the worker
            SuggestSettings(corridor_m=corridor_m)
        except ValueError as error:
            raise SubmissionError(str(error)) from error
        with self._lock:
            running = self._jobs.get(assessment_id)
            if running is not None and running.active:
                raise ConflictError(f"a suggestion for assessment {assessment_id} is under way")
            if sum(job.active for job in self._jobs.values()) >= self.max_active:
                raise BusyError(
                    f"{self.max_active} route suggestions are under way; try again later"
                )
            search = self.queue.run(run_suggestion, request, corridor_m, self.queue.render_png)
            job = SuggestionJob(assessment_id, corridor_m)
            self._jobs.pop(assessment_id, None)  # the replaced one: this is the newest
            self._jobs[assessment_id] = job
            self._forget_oldest()
        self._dispatch.submit(self._run, job, request, search, operator)
        return job

    def _forget_oldest(self) -> None:
        """Keep ``max_kept`` jobs: the oldest finished go (active ones are at most
        ``max_active``)."""
        finished = [key for key, job in self._jobs.items() if not job.active]
        for key in finished[: max(0, len(self._jobs) - self.max_kept)]:
            del self._jobs[key]

    def _request(self, assessment_id: int) -> AssessmentRequest:
        record = self.store.assessment(assessment_id)
        if record.status is not AssessmentStatus.DONE:
            raise ConflictError(f"assessment {assessment_id} is {record.status.value}, not done")
        result = record.result or {}
        map_name = str(result.get("map", "default"))
        if map_name not in API_MAPS:
            raise SubmissionError(
                f"assessment {assessment_id} is on map {map_name!r}; suggestions use "
                f"{', '.join(API_MAPS)}"
            )
        rate = result.get("assumptions", {}).get("loss_of_control_per_h")
        config = replace(AssessmentConfig(), threshold=record.threshold)
        if rate is not None:
            config = replace(config, loss_of_control_per_h=float(rate))
        mission = self.store.mission(record.mission_id)
        name = mission.name or f"mission {mission.id}"
        return AssessmentRequest(mission.content, mission.format, name, map_name, config)

    def _run(
        self,
        job: SuggestionJob,
        request: AssessmentRequest,
        search: Future[SuggestionOutcome],
        operator: str | None,
    ) -> None:
        job.status = "running"
        try:
            job.result = self._store(job, request, search.result(), operator)
        except Exception as error:  # any failure is the job's outcome, not a crash
            log.warning("suggestion for assessment %d failed: %s", job.assessment_id, error)
            job.error = str(error) or type(error).__name__
            job.status = "failed"
            return
        job.status = "done"

    def _store(
        self,
        job: SuggestionJob,
        request: AssessmentRequest,
        outcome: SuggestionOutcome,
        operator: str | None,
    ) -> dict[str, Any]:
        """Store the variant and its assessment; the figures the API shows."""
        mission = self.store.add_mission(outcome.plan, name=f"suggested {request.name}")
        record = queue_assessment(
            self.store, mission.id, threshold=request.config.threshold, operator=operator
        )
        complete_submission(self.store, record.id, outcome.assessment, outcome.artifacts)
        before = self.store.assessment(job.assessment_id).risk
        after = outcome.assessment
        search = outcome.search
        return {
            "corridor_m": job.corridor_m,
            "threshold": request.config.threshold,
            "risk_before": before,
            "risk_after": after.risk,
            "verdict": after.verdict.value,
            "accepted": after.verdict is Verdict.ACCEPT,  # within the threshold, no reason
            "extra_distance_m": search["extra_distance_m"],
            "extra_time_s": search["extra_time_s"],
            "note": search["note"],
            "search": search,
            "assessment_id": record.id,
            "mission_id": mission.id,
            "plan": json.loads(outcome.plan),
        }

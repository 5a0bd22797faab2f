"""``/assessments/{id}/suggestion``: a lower-risk route for an assessed mission (operators).

``POST`` starts the search (``prreach-gcs assess --suggest``: same fixed points, new route
within ``corridor_m``) in the assessment worker and answers 202; ``GET`` shows its status,
then the risk before and after, the extra distance and time, the verdict, the suggested
``.plan`` and the id of the variant's own stored assessment.  Suggestions are kept by the API
process that ran them (see :mod:`prreach_gcs.service.suggestion_jobs`).
"""

from __future__ import annotations

import threading
from typing import Any, Literal

import anyio
from fastapi import APIRouter, Request, Response
from pydantic import Field

from prreach_gcs.api.deps import OperatorCaller, QueueDep, Reader, StoreDep
from prreach_gcs.api.params import RecordId
from prreach_gcs.api.schemas import API_PREFIX, Schema
from prreach_gcs.service.jobs import AssessmentQueue
from prreach_gcs.service.suggestion_jobs import SuggestionJob, SuggestionJobs
from prreach_gcs.store import Assessment
from prreach_gcs.store.queries import find

router = APIRouter(prefix="/assessments", tags=["assessments"])

_LOCK = threading.Lock()  # one SuggestionJobs per app, made on first use


class SuggestionRequest(Schema):
    corridor_m: float = Field(
        150.0, ge=30, le=500, description="how far (m) the route may leave the original one"
    )


class SuggestionResult(Schema):
    corridor_m: float
    threshold: float
    risk_before: float | None = Field(description="the assessed mission's risk per flight")
    risk_after: float = Field(description="the suggested mission's, by the full assessment")
    verdict: str = Field(description="the suggested mission's verdict: accept or reject")
    accepted: bool
    extra_distance_m: float
    extra_time_s: float
    note: str = Field(description="what the search found, or how close it came")
    search: dict[str, Any] = Field(description="every variant the search scored")
    assessment_id: int = Field(description="the suggested mission's own stored assessment")
    mission_id: int
    plan: dict[str, Any] = Field(description="the suggested mission as a QGroundControl .plan")


class SuggestionStatus(Schema):
    assessment_id: int
    status: Literal["none", "queued", "running", "done", "failed"]
    corridor_m: float | None
    error: str | None
    result: SuggestionResult | None
    links: dict[str, str]


def suggestion_jobs(request: Request, queue: AssessmentQueue) -> SuggestionJobs:
    state = request.app.state
    with _LOCK:
        jobs = getattr(state, "suggestions", None)
        if jobs is None:
            jobs = state.suggestions = SuggestionJobs(state.store, queue)
        return jobs


def _status(assessment_id: int, job: SuggestionJob | None) -> SuggestionStatus:
    location = f"{API_PREFIX}/assessments/{assessment_id}/suggestion"
    links = {"self": location, "assessment": f"{API_PREFIX}/assessments/{assessment_id}"}
    if job is None:
        return SuggestionStatus(assessment_id=assessment_id, status="none", corridor_m=None,
                                error=None, result=None, links=links)  # fmt: skip
    if job.result is not None:
        links["suggested"] = f"{API_PREFIX}/assessments/{job.result['assessment_id']}"
    return SuggestionStatus(
        assessment_id=assessment_id,
        status=job.status,  # type: ignore[arg-type]
        corridor_m=job.corridor_m,
        error=job.error,
        result=None if job.result is None else SuggestionResult(**job.result),
        links=links,
    )


@router.post(
    "/{assessment_id}/suggestion",
    status_code=202,
    summary="Search a lower-risk route for the assessed mission (operators)",
    responses={
        409: {"description": "not assessed yet, or a search of it is under way"},
        503: {"description": "no worker, or too many searches (see Retry-After)"},
    },
)
async def suggest(
    assessment_id: RecordId,
    caller: OperatorCaller,
    store: StoreDep,
    queue: QueueDep,
    request: Request,
    response: Response,
    body: SuggestionRequest | None = None,
) -> SuggestionStatus:
    find(store, Assessment, assessment_id, caller.scope)  # 404 for another organisation's
    corridor_m = (body or SuggestionRequest()).corridor_m
    jobs = suggestion_jobs(request, queue)
    job = await anyio.to_thread.run_sync(
        lambda: jobs.submit(assessment_id, corridor_m, caller.token.operator)
    )
    request.state.audit = {"assessment_id": assessment_id, "corridor_m": corridor_m}
    status = _status(assessment_id, job)
    response.headers["Location"] = status.links["self"]
    return status


@router.get("/{assessment_id}/suggestion", summary="The route suggestion: status, then result")
def get_suggestion(
    assessment_id: RecordId, caller: Reader, store: StoreDep, request: Request
) -> SuggestionStatus:
    find(store, Assessment, assessment_id, caller.scope)
    jobs = getattr(request.app.state, "suggestions", None)
    return _status(assessment_id, None if jobs is None else jobs.job(assessment_id))

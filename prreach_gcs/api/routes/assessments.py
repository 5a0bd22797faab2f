"""``/assessments``: pre-flight risk assessments, submitted by operators or made on connect.

``POST`` takes the mission file itself as the body: a QGroundControl ``.plan`` as
``application/json`` or a ``QGC WPL 110`` file as ``text/plain``.  It answers 202 at once;
the assessment runs in a worker and ``GET`` shows its status, then its result.
"""

from __future__ import annotations

import json
from typing import Annotated, Literal

import anyio
from fastapi import APIRouter, Query, Request, Response

from prreach_gcs.api.deps import (
    Caller,
    DetailsDep,
    OperatorCaller,
    QueueDep,
    Reader,
    StoreDep,
    run_read,
)
from prreach_gcs.api.params import IdFilter, RecordId, WindowDep, listed
from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.schemas import (
    API_PREFIX,
    AssessmentAccepted,
    AssessmentDetail,
    AssessmentSummary,
    Page,
)
from prreach_gcs.api.views import assessment_summary
from prreach_gcs.domain import HazardModelName
from prreach_gcs.service.jobs import (
    AssessmentQueue,
    AssessmentRequest,
    SubmissionError,
    make_request,
)
from prreach_gcs.store import Assessment, AssessmentStatus, Store, Verdict
from prreach_gcs.store.queries import find
from prreach_gcs.store.submissions import AssessmentArtifacts, artifacts

router = APIRouter(prefix="/assessments", tags=["assessments"])

FORMATS = {"application/json": "plan", "text/plain": "wpl"}
GEOJSON = "application/geo+json"
MISSION_BODY = {
    "required": True,
    "description": "the mission file: a .plan (application/json) or QGC WPL 110 (text/plain)",
    "content": {
        "application/json": {"schema": {"type": "object"}},
        "text/plain": {"schema": {"type": "string"}},
    },
}


@router.get("", summary="Assessments, newest first")
async def list_assessments(
    caller: Reader,
    store: StoreDep,
    window: WindowDep,
    operator: Annotated[
        str | None, Query(description="submitted by or for this organisation")
    ] = None,
    vehicle_id: IdFilter = None,
    verdict: Verdict | None = None,
    status: AssessmentStatus | None = None,
) -> Page[AssessmentSummary]:
    return await listed(
        store, Assessment, caller, window, assessment_summary, operator=operator,
        vehicle_id=vehicle_id, verdict=verdict, status=status,
    )  # fmt: skip


@router.post(
    "",
    status_code=202,
    summary="Submit a mission file for assessment",
    openapi_extra={"requestBody": MISSION_BODY},
    responses={
        413: {"description": "body over the limit"},
        415: {"description": "neither application/json nor text/plain"},
        503: {"description": "no assessment worker, or its queue is full (see Retry-After)"},
    },
)
async def submit_assessment(
    request: Request,
    response: Response,
    caller: OperatorCaller,
    queue: QueueDep,
    map: Annotated[Literal["default", "philadelphia"], Query(description="hazard map")] = "default",
    threshold: Annotated[
        float | None, Query(gt=0, lt=1, description="acceptable risk per flight")
    ] = None,
    loss_rate: Annotated[
        float | None, Query(gt=0, description="loss-of-control rate per flight hour")
    ] = None,
    hazard_model: Annotated[
        HazardModelName | None,
        Query(
            description="what each cause does: city (sourced, the default) or uniform "
            "(the paper's); see docs/engine.md"
        ),
    ] = None,
    name: Annotated[str | None, Query(max_length=200, description="the file's name")] = None,
) -> AssessmentAccepted:
    media_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    file_format = FORMATS.get(media_type)
    if file_format is None:
        raise ProblemError(
            415, f"content type {media_type or 'none'!r}: send application/json or text/plain"
        )
    name = name or f"mission.{'plan' if file_format == 'plan' else 'waypoints'}"
    content = _text(await request.body(), name)
    try:
        job = make_request(
            content,
            file_format=file_format,
            name=name,
            map_name=map,
            threshold=threshold,
            loss_rate_per_h=loss_rate,
            hazard_model=hazard_model,
        )
        record = await _submit(queue, job, caller.token.operator)
    except SubmissionError as error:
        raise _bad_mission(error) from error
    request.state.audit = {
        "assessment_id": record.id,
        "file": name,
        "mission_id": record.mission_id,
    }
    location = f"{API_PREFIX}/assessments/{record.id}"
    response.headers["Location"] = location
    return AssessmentAccepted(id=record.id, status="queued", links={"self": location})


async def _submit(
    queue: AssessmentQueue, job: AssessmentRequest, operator: str | None
) -> Assessment:
    return await anyio.to_thread.run_sync(lambda: queue.submit(job, operator=operator))


def _text(body: bytes, name: str) -> str:
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError as error:
        raise _bad_mission(
            SubmissionError(f"not UTF-8 text ({error.reason})", file=name)
        ) from error


def _bad_mission(error: SubmissionError) -> ProblemError:
    where = {"file": error.file, "item": error.item, "field": error.field}
    return ProblemError(
        422, str(error), errors=[{"location": "body", "message": error.reason, **where}]
    )


@router.get(
    "/{assessment_id}",
    summary="An assessment: status, verdict, risks, gain sets",
    response_model=AssessmentDetail,
)
async def get_assessment(assessment_id: RecordId, caller: Reader, details: DetailsDep) -> Response:
    # Served as bytes, not through the response model's validation (the schemathesis test
    # checks what is served).
    body = await run_read(details.store, lambda: details.body(assessment_id, caller.scope))
    return Response(body, media_type="application/json")


def _artifacts(store: Store, assessment_id: RecordId, caller: Caller) -> AssessmentArtifacts:
    record = find(store, Assessment, assessment_id, caller.scope)
    found = artifacts(store, assessment_id)
    if found is None:
        state = "not done yet" if record.status in ("queued", "running") else "has no geometry"
        raise ProblemError(404, f"assessment {assessment_id} {state}")
    return found


@router.get(
    "/{assessment_id}/geometry",
    summary="The mission and each window's reach-set footprints per cause (GeoJSON, WGS84)",
    responses={200: {"content": {GEOJSON: {"schema": {"type": "object"}}}}},
)
def get_geometry(assessment_id: RecordId, caller: Reader, store: StoreDep) -> Response:
    geometry = _artifacts(store, assessment_id, caller).geometry
    return Response(json.dumps(geometry), media_type=GEOJSON)


@router.get(
    "/{assessment_id}/plot.png",
    summary="The map, the mission and its reach sets (PNG)",
    responses={200: {"content": {"image/png": {}}}},
)
def get_plot(assessment_id: RecordId, caller: Reader, store: StoreDep) -> Response:
    png = _artifacts(store, assessment_id, caller).plot_png
    if png is None:
        raise ProblemError(404, f"assessment {assessment_id} has no plot (none was drawn)")
    return Response(png, media_type="image/png")

"""``/assessment-batches``: many missions assessed at once, one Dask task each (operators
submit, everyone reads their own; regulators read all).

``POST`` takes the mission files' texts in one JSON body and answers 202 at once with every
mission queued; ``GET`` shows the batch's status, its counts (queued, running, done, failed)
and each mission's status, verdict, risk and assessment id, or the one-line error that
stopped it.  A bad mission fails alone: the rest of the batch carries on.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

import anyio
from fastapi import APIRouter, Query, Request, Response
from pydantic import Field

from prreach_gcs.api.deps import BatchesDep, OperatorCaller, Reader, StoreDep, run_read
from prreach_gcs.api.params import RecordId, WindowDep, page_of
from prreach_gcs.api.schemas import API_PREFIX, Page, Schema
from prreach_gcs.mission import DEFAULT_CRUISE_SPEED_M_S
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.batches import BatchRequest
from prreach_gcs.store import AssessmentBatch, AssessmentStatus
from prreach_gcs.store.queries import batch_counts, find, list_page

router = APIRouter(prefix="/assessment-batches", tags=["assessment batches"])

MAX_MISSIONS = 1000
DEFAULTS = AssessmentConfig()
ItemStatus = Literal["queued", "running", "done", "failed"]


NO_NUL = r"^[^\x00]*$"  # text columns (PostgreSQL's) cannot hold NUL, and no mission has one


class BatchMission(Schema):
    name: str = Field(min_length=1, max_length=1000, pattern=NO_NUL, description="the file's name")
    content: str = Field(pattern=NO_NUL, description="the file: .plan JSON or QGC WPL 110 text")


class BatchSubmission(Schema):
    missions: list[BatchMission] = Field(min_length=1, max_length=MAX_MISSIONS)
    map: Literal["default", "philadelphia"] = "default"
    threshold: float = Field(DEFAULTS.threshold, gt=0, lt=1)
    solve_gains: bool = Field(True, description="PRR-offline gain sets too (as assess does)")
    cruise_speed_m_s: float = Field(
        DEFAULT_CRUISE_SPEED_M_S, gt=0, le=100, description="speed of WPL files, which carry none"
    )


class BatchAccepted(Schema):
    id: int
    status: Literal["running"]
    total: int
    links: dict[str, str]


class BatchCounts(Schema):
    queued: int
    running: int
    done: int
    failed: int


class BatchItemPublic(Schema):
    file: str
    status: ItemStatus
    sha256: str | None
    verdict: Literal["accept", "reject"] | None
    risk: float | None
    error: str | None
    assessment_id: int | None


class BatchSummary(Schema):
    id: int
    status: Literal["running", "done", "failed"]
    operator: str | None
    total: int
    counts: BatchCounts
    created_at: datetime
    finished_at: datetime | None
    links: dict[str, str]


class BatchDetail(BatchSummary):
    items: list[BatchItemPublic] = Field(description="every mission, in the order submitted")


@router.get("", summary="Assessment batches, newest first")
async def list_batches(
    caller: Reader,
    store: StoreDep,
    window: WindowDep,
    operator: Annotated[str | None, Query(description="submitted by this organisation")] = None,
) -> Page[BatchSummary]:
    def read() -> Page[BatchSummary]:
        page = list_page(store, AssessmentBatch, caller.scope, window, operator=operator)
        counts = batch_counts(store, [batch.id for batch in page.items])
        return page_of(
            page, lambda batch: BatchSummary.model_validate(_fields(batch, counts[batch.id]))
        )

    return await run_read(store, read)


@router.post(
    "",
    status_code=202,
    summary="Submit mission files for assessment as one batch (one Dask task each)",
    responses={503: {"description": "this service runs no batches"}},
)
async def submit_batch(
    submission: BatchSubmission,
    request: Request,
    response: Response,
    caller: OperatorCaller,
    runner: BatchesDep,
) -> BatchAccepted:
    config = AssessmentConfig(threshold=submission.threshold, solve_gains=submission.solve_gains)
    batch_request = BatchRequest(
        missions=[(mission.name, mission.content) for mission in submission.missions],
        map_name=submission.map,
        config=config,
        cruise_speed_m_s=submission.cruise_speed_m_s,
        operator=caller.token.operator,
    )
    batch = await anyio.to_thread.run_sync(lambda: runner.submit(batch_request))
    request.state.audit = {"batch_id": batch.id, "missions": batch.total}
    location = f"{API_PREFIX}/assessment-batches/{batch.id}"
    response.headers["Location"] = location
    return BatchAccepted(id=batch.id, status="running", total=batch.total,
                         links={"self": location})  # fmt: skip


@router.get("/{batch_id}", summary="A batch: status, counts, and each mission")
async def get_batch(batch_id: RecordId, caller: Reader, store: StoreDep) -> BatchDetail:
    batch = await run_read(store, lambda: find(store, AssessmentBatch, batch_id, caller.scope))
    items = [BatchItemPublic.model_validate(item) for item in batch.items]
    counts = dict.fromkeys((status.value for status in AssessmentStatus), 0)
    for item in batch.items:
        counts[item.status.value] += 1
    return BatchDetail.model_validate({**_fields(batch, counts), "items": items})


def _fields(batch: AssessmentBatch, counts: dict[str, int]) -> dict[str, object]:
    return {
        "id": batch.id,
        "status": batch.status.value,
        "operator": batch.operator,
        "total": batch.total,
        "counts": BatchCounts.model_validate(counts),
        "created_at": batch.created_at,
        "finished_at": batch.finished_at,
        "links": {"self": f"{API_PREFIX}/assessment-batches/{batch.id}"},
    }

"""``/assessment-batches``: many missions assessed at once on Dask (operators submit).

``POST`` takes the mission files' texts in one JSON body and answers 202 at once; ``GET``
shows the batch's status and counts, and each finished mission's verdict, risk and
assessment id, or the one-line error that stopped it.
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal

import anyio
from fastapi import APIRouter, Response
from pydantic import Field

from prreach_gcs.api.deps import BatchesDep, OperatorCaller, Reader, StoreDep
from prreach_gcs.api.schemas import API_PREFIX, Schema
from prreach_gcs.batch import MissionSource
from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import DEFAULT_CRUISE_SPEED_M_S
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.store import AssessmentBatch
from prreach_gcs.store.queries import find

router = APIRouter(prefix="/assessment-batches", tags=["assessment batches"])

MAX_MISSIONS = 1000
DEFAULTS = AssessmentConfig()


class BatchMission(Schema):
    name: str = Field(min_length=1, max_length=1000, description="the file's name")
    content: str = Field(description="the file: .plan JSON or QGC WPL 110 text")


class BatchSubmission(Schema):
    missions: list[BatchMission] = Field(min_length=1, max_length=MAX_MISSIONS)
    map: Literal["default", "philadelphia"] = "default"
    threshold: float = Field(DEFAULTS.threshold, gt=0, lt=1)
    solve_gains: bool = Field(True, description="PRR-offline gain sets too (as assess does)")
    cruise_speed_m_s: float = Field(
        DEFAULT_CRUISE_SPEED_M_S, gt=0, description="speed of WPL files, which carry none"
    )


class BatchAccepted(Schema):
    id: int
    status: Literal["running"]
    total: int
    links: dict[str, str]


class BatchItemPublic(Schema):
    file: str
    sha256: str | None
    verdict: Literal["accept", "reject"] | None
    risk: float | None
    error: str | None
    assessment_id: int | None


class BatchPublic(Schema):
    id: int
    status: Literal["running", "done", "failed"]
    operator: str | None
    total: int
    assessed: int
    failed: int
    pending: int
    created_at: datetime
    finished_at: datetime | None
    items: list[BatchItemPublic] = Field(description="finished missions, in finishing order")


@router.post(
    "",
    status_code=202,
    summary="Submit mission files for assessment as one batch (one Dask task each)",
    responses={503: {"description": "this service runs no batches"}},
)
async def submit_batch(
    submission: BatchSubmission, response: Response, caller: OperatorCaller, runner: BatchesDep
) -> BatchAccepted:
    config = AssessmentConfig(threshold=submission.threshold, solve_gains=submission.solve_gains)
    named = await anyio.to_thread.run_sync(load_map, submission.map)
    sources = [MissionSource(mission.name, mission.content) for mission in submission.missions]
    batch = await anyio.to_thread.run_sync(
        lambda: runner.submit(
            sources,
            named=named,
            config=config,
            cruise_speed_m_s=submission.cruise_speed_m_s,
            operator=caller.token.operator,
        )
    )
    location = f"{API_PREFIX}/assessment-batches/{batch.id}"
    response.headers["Location"] = location
    return BatchAccepted(id=batch.id, status="running", total=batch.total,
                         links={"self": location})  # fmt: skip


@router.get("/{batch_id}", summary="A batch: status, counts, and each finished mission")
def get_batch(batch_id: int, caller: Reader, store: StoreDep) -> BatchPublic:
    batch: AssessmentBatch = find(store, AssessmentBatch, batch_id, caller.scope)
    failed = sum(item.error is not None for item in batch.items)
    return BatchPublic(
        id=batch.id,
        status=batch.status.value,
        operator=batch.operator,
        total=batch.total,
        assessed=len(batch.items) - failed,
        failed=failed,
        pending=batch.total - len(batch.items),
        created_at=batch.created_at,
        finished_at=batch.finished_at,
        items=[BatchItemPublic.model_validate(item) for item in batch.items],
    )

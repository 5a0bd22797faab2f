"""``/assessments``: pre-flight risk assessments, submitted by operators or made on connect."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from prreach_gcs.api.deps import Reader, StoreDep
from prreach_gcs.api.paging import PagingDep, TimesDep, page_of
from prreach_gcs.api.schemas import AssessmentDetail, AssessmentSummary, Page
from prreach_gcs.api.views import assessment_detail, assessment_summary
from prreach_gcs.store import Assessment, AssessmentStatus, Verdict
from prreach_gcs.store.queries import find, list_page

router = APIRouter(prefix="/assessments", tags=["assessments"])


@router.get("", summary="Assessments, newest first")
def list_assessments(
    caller: Reader,
    store: StoreDep,
    paging: PagingDep,
    times: TimesDep,
    operator: Annotated[
        str | None, Query(description="submitted by or for this organisation")
    ] = None,
    vehicle_id: int | None = None,
    verdict: Verdict | None = None,
    status: AssessmentStatus | None = None,
) -> Page[AssessmentSummary]:
    page = list_page(
        store,
        Assessment,
        caller.scope,
        limit=paging.limit,
        before_id=paging.before_id,
        times=times,
        operator=operator,
        vehicle_id=vehicle_id,
        verdict=verdict,
        status=status,
    )
    return page_of(page, assessment_summary)


@router.get("/{assessment_id}", summary="An assessment: status, verdict, risks, gain sets")
def get_assessment(assessment_id: int, caller: Reader, store: StoreDep) -> AssessmentDetail:
    return assessment_detail(find(store, Assessment, assessment_id, caller.scope), store)

"""``/gain-sets``: gain matrices (baseline, PRR-offline, PRR-online), their verification and
upload outcome."""

from __future__ import annotations

from fastapi import APIRouter

from prreach_gcs.api.deps import Reader, StoreDep, run_read
from prreach_gcs.api.params import IdFilter, RecordId, WindowDep, listed
from prreach_gcs.api.schemas import GainSetDetail, GainSetSummary, Page
from prreach_gcs.api.views import gain_set_detail, gain_set_summary
from prreach_gcs.store import GainSet
from prreach_gcs.store.queries import find

router = APIRouter(prefix="/gain-sets", tags=["gain sets"])


@router.get("", summary="Gain sets, newest first (without their matrices)")
async def list_gain_sets(
    caller: Reader,
    store: StoreDep,
    window: WindowDep,
    vehicle_id: IdFilter = None,
    flight_id: IdFilter = None,
    assessment_id: IdFilter = None,
    operator: str | None = None,
) -> Page[GainSetSummary]:
    return await listed(
        store, GainSet, caller, window, gain_set_summary, vehicle_id=vehicle_id,
        flight_id=flight_id, assessment_id=assessment_id, operator=operator,
    )  # fmt: skip


@router.get("/{gain_set_id}", summary="A gain set with its 4 x 12 matrix")
async def get_gain_set(gain_set_id: RecordId, caller: Reader, store: StoreDep) -> GainSetDetail:
    return await run_read(
        store, lambda: gain_set_detail(find(store, GainSet, gain_set_id, caller.scope))
    )

"""``/flights``: armed-to-disarmed flights of the vehicles."""

from __future__ import annotations

from fastapi import APIRouter

from prreach_gcs.api.deps import Reader, StoreDep, run_read
from prreach_gcs.api.params import IdFilter, RecordId, WindowDep, listed
from prreach_gcs.api.schemas import FlightPublic, Page
from prreach_gcs.api.views import flight_view
from prreach_gcs.store import Flight
from prreach_gcs.store.queries import find

router = APIRouter(prefix="/flights", tags=["flights"])


@router.get("", summary="Flights, newest first")
async def list_flights(
    caller: Reader,
    store: StoreDep,
    window: WindowDep,
    vehicle_id: IdFilter = None,
    operator: str | None = None,
) -> Page[FlightPublic]:
    return await listed(
        store, Flight, caller, window, flight_view, vehicle_id=vehicle_id, operator=operator
    )


@router.get("/{flight_id}", summary="A flight")
async def get_flight(flight_id: RecordId, caller: Reader, store: StoreDep) -> FlightPublic:
    return await run_read(store, lambda: flight_view(find(store, Flight, flight_id, caller.scope)))

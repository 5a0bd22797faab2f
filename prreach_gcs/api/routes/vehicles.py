"""``/vehicles``: the fleet, each vehicle's live state, its events and the operator controls."""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request

from prreach_gcs.api.deps import AdminCaller, FleetDep, OperatorCaller, Reader, StoreDep, run_read
from prreach_gcs.api.params import IdFilter, RecordId, WindowDep, page_of
from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.routes.events import KindsFilter, list_events
from prreach_gcs.api.schemas import (
    ArmThreshold,
    EventPublic,
    Page,
    VehicleOwner,
    VehiclePublic,
)
from prreach_gcs.api.views import vehicle_view, vehicle_views
from prreach_gcs.store import Vehicle
from prreach_gcs.store.access import assign_vehicle
from prreach_gcs.store.queries import find, list_page

router = APIRouter(prefix="/vehicles", tags=["vehicles"])


@router.get("", summary="List vehicles")
async def list_vehicles(
    caller: Reader,
    store: StoreDep,
    fleet: FleetDep,
    window: WindowDep,
    operator: Annotated[str | None, Query(description="only this organisation's")] = None,
) -> Page[VehiclePublic]:
    def read() -> Page[VehiclePublic]:
        page = list_page(store, Vehicle, caller.scope, window, operator=operator)
        views = vehicle_views(page.items, store, fleet)
        return page_of(replace(page, items=views), lambda view: view)

    return await run_read(store, read)


@router.get("/{vehicle_id}", summary="A vehicle and its live state")
async def get_vehicle(
    vehicle_id: RecordId, caller: Reader, store: StoreDep, fleet: FleetDep
) -> VehiclePublic:
    return await run_read(
        store, lambda: vehicle_view(find(store, Vehicle, vehicle_id, caller.scope), store, fleet)
    )


@router.get("/{vehicle_id}/events", summary="A vehicle's events, newest first")
async def vehicle_events(
    vehicle_id: RecordId,
    caller: Reader,
    store: StoreDep,
    window: WindowDep,
    kind: KindsFilter = None,
    flight_id: IdFilter = None,
) -> Page[EventPublic]:
    # 404 for another organisation's
    await run_read(store, lambda: find(store, Vehicle, vehicle_id, caller.scope))
    return await list_events(caller, store, window, vehicle_id, flight_id, kind)


def _not_linked(vehicle_id: int) -> ProblemError:
    return ProblemError(409, f"vehicle {vehicle_id} has no link to this service (is it connected?)")


NOT_LINKED: dict[int | str, dict[str, Any]] = {
    409: {"description": "no link of this service serves the vehicle"}
}


@router.put(
    "/{vehicle_id}/arm-threshold",
    summary="Set the risk above which arming is denied",
    responses=NOT_LINKED,
)
def set_arm_threshold(
    vehicle_id: RecordId,
    body: ArmThreshold,
    caller: OperatorCaller,
    store: StoreDep,
    fleet: FleetDep,
) -> VehiclePublic:
    vehicle = find(store, Vehicle, vehicle_id, caller.scope)
    if fleet is None or not fleet.set_arm_threshold(vehicle_id, body.threshold):
        raise _not_linked(vehicle_id)
    return vehicle_view(vehicle, store, fleet)


@router.post(
    "/{vehicle_id}/reassess",
    status_code=202,
    summary="Assess the vehicle's current mission again",
    responses=NOT_LINKED,
)
def reassess(
    vehicle_id: RecordId, caller: OperatorCaller, store: StoreDep, fleet: FleetDep
) -> VehiclePublic:
    vehicle = find(store, Vehicle, vehicle_id, caller.scope)
    if fleet is None or not fleet.reassess(vehicle_id):
        raise _not_linked(vehicle_id)
    return vehicle_view(vehicle, store, fleet)


@router.put("/{vehicle_id}/operator", summary="Assign the vehicle to an organisation (admin)")
def set_owner(
    vehicle_id: RecordId,
    body: VehicleOwner,
    caller: AdminCaller,
    store: StoreDep,
    fleet: FleetDep,
    request: Request,
) -> VehiclePublic:
    find(store, Vehicle, vehicle_id, caller.scope)
    request.state.audit = {"operator": body.operator}
    return vehicle_view(assign_vehicle(store, vehicle_id, body.operator), store, fleet)

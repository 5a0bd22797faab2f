"""Store records as API schemas (one function per resource, with its links)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

from sqlalchemy import Row

from prreach_gcs.api.schemas import (
    API_PREFIX,
    AssessmentDetail,
    AssessmentSummary,
    EventPublic,
    FlightPublic,
    GainSetDetail,
    GainSetSummary,
    Position,
    RiskRowPublic,
    RiskToGo,
    VehicleLive,
    VehiclePublic,
)
from prreach_gcs.service.fleet import Fleet
from prreach_gcs.store import (
    Assessment,
    AssessmentStatus,
    Event,
    Flight,
    GainSet,
    Store,
    Vehicle,
    queries,
)

__all__ = [
    "AssessmentDetails",
    "assessment_detail_json",
    "assessment_summary",
    "event_view",
    "flight_view",
    "gain_set_detail",
    "gain_set_summary",
    "vehicle_view",
    "vehicle_views",
]


def vehicle_view(vehicle: Vehicle, store: Store, fleet: Fleet | None) -> VehiclePublic:
    (view,) = vehicle_views([vehicle], store, fleet)
    return view


def vehicle_views(
    vehicles: Sequence[Vehicle], store: Store, fleet: Fleet | None
) -> list[VehiclePublic]:
    """The views of ``vehicles``, in a fixed number of queries whatever their number."""
    extras = queries.vehicle_extras(store, [vehicle.id for vehicle in vehicles])
    return [_vehicle(v, extras[v.id], fleet) for v in vehicles]


def _vehicle(vehicle: Vehicle, extras: queries.VehicleExtras, fleet: Fleet | None) -> VehiclePublic:
    base = f"{API_PREFIX}/vehicles/{vehicle.id}"
    state = None if fleet is None else fleet.live(vehicle.id)
    live = None
    if state is not None:
        position = (
            None
            if state.position_wgs84 is None
            else Position(
                latitude_deg=state.position_wgs84[0],
                longitude_deg=state.position_wgs84[1],
                altitude_m=state.position_wgs84[2],
            )
        )
        live = VehicleLive(
            connected=state.connected,
            armed=state.armed,
            mode=state.mode,
            position=position,
            hazards=list(state.hazards),
            arm_threshold=state.arm_threshold,
            assessing=state.assessing,
        )
    active, risk_event = extras.active_gain_set, extras.risk_to_go
    return VehiclePublic(
        id=vehicle.id,
        key=vehicle.key,
        system_id=vehicle.system_id,
        component_id=vehicle.component_id,
        name=vehicle.name,
        operator=vehicle.operator,
        created_at=vehicle.created_at,
        last_seen_at=vehicle.last_seen_at,
        live=live,
        active_gain_set=None if active is None else gain_set_summary(active),
        risk_to_go=None if risk_event is None else _risk_to_go(risk_event),
        links={
            "self": base,
            "events": f"{base}/events",
            "flights": f"{API_PREFIX}/flights?vehicle_id={vehicle.id}",
            "assessments": f"{API_PREFIX}/assessments?vehicle_id={vehicle.id}",
            "gain_sets": f"{API_PREFIX}/gain-sets?vehicle_id={vehicle.id}",
        },
    )


def _risk_to_go(event: Event) -> RiskToGo:
    details = event.details
    return RiskToGo(
        event_id=event.id,
        wall_time=event.wall_time,
        cause=details.get("cause"),
        mission_time_s=details.get("mission_time_s"),
        before=details.get("before"),
        after=details.get("after"),
    )


def event_view(event: Event) -> EventPublic:
    return EventPublic(
        id=event.id,
        kind=event.kind.value,
        vehicle_id=event.vehicle_id,
        flight_id=event.flight_id,
        wall_time=event.wall_time,
        monotonic_s=event.monotonic_s,
        details=event.details,
    )


def flight_view(flight: Flight) -> FlightPublic:
    return FlightPublic(
        id=flight.id,
        vehicle_id=flight.vehicle_id,
        mission_id=flight.mission_id,
        started_at=flight.started_at,
        ended_at=flight.ended_at,
        links={
            "self": f"{API_PREFIX}/flights/{flight.id}",
            "vehicle": f"{API_PREFIX}/vehicles/{flight.vehicle_id}",
            "events": f"{API_PREFIX}/vehicles/{flight.vehicle_id}/events?flight_id={flight.id}",
            "gain_sets": f"{API_PREFIX}/gain-sets?flight_id={flight.id}",
        },
    )


def gain_set_summary(gain_set: GainSet | Row[Any]) -> GainSetSummary:
    return GainSetSummary.model_validate(_gain_set_fields(gain_set))


def gain_set_detail(gain_set: GainSet) -> GainSetDetail:
    return GainSetDetail.model_validate({**_gain_set_fields(gain_set), "matrix": gain_set.matrix})


def _gain_set_fields(gain_set: GainSet | Row[Any]) -> dict[str, object]:
    # An ORM object or a Core row of its table (as assessment_record reads them).
    return {
        "id": gain_set.id,
        "origin": gain_set.origin.value,
        "cause": gain_set.cause,
        "outcome": gain_set.outcome,
        "status": gain_set.status.value,
        "gain_id": gain_set.gain_id,
        "risk": gain_set.risk,
        "assessment_id": gain_set.assessment_id,
        "vehicle_id": gain_set.vehicle_id,
        "flight_id": gain_set.flight_id,
        "verification": gain_set.details,
        "created_at": gain_set.created_at,
        "updated_at": gain_set.updated_at,
    }


def assessment_summary(assessment: Assessment) -> AssessmentSummary:
    return AssessmentSummary.model_validate(_assessment_fields(assessment))


def assessment_detail_json(record: queries.AssessmentRecord) -> bytes:
    """The :class:`AssessmentDetail` of ``record`` as served, its ``result`` document spliced
    in as stored (it is JSON already)."""
    assessment = record.assessment
    # Built from the store's rows, whose types are the schema's: constructed, not validated
    # (validation was half the cost of a read; the schemathesis test checks what is served).
    detail = AssessmentDetail.model_construct(
        **_assessment_fields(assessment),
        error=assessment.error,
        reason=assessment.reason,
        engine_version=assessment.engine_version,
        risks=[
            RiskRowPublic.model_construct(leg=r.leg, cause=r.cause, outcome=r.outcome, risk=r.risk)
            for r in record.risks
        ],
        gain_sets=[GainSetSummary.model_construct(**_gain_set_fields(g)) for g in record.gain_sets],
        artifacts_ready=record.artifacts_ready,
    )
    fields = detail.model_dump_json(exclude={"result"}).encode()
    result = b"null" if record.result_json is None else record.result_json.encode()
    return fields[:-1] + b',"result":' + result + b"}"  # last, as the schema has it


class AssessmentDetails:
    """Assessments' details as served, from ``store``, the ``size`` done ones read last kept
    with the live rows (:func:`~prreach_gcs.store.queries.assessment_live_rows`) they were
    built from and served again only while those rows are the same: a gain set's change or
    stored artifacts show at once, and a recreated database (another creation time) never
    gets another's detail."""

    def __init__(self, store: Store, size: int = 256) -> None:
        self.store, self.size = store, size
        self._kept: OrderedDict[int, tuple[tuple[Any, ...], bytes]] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._kept)

    def body(self, assessment_id: int, scope: queries.Scope) -> bytes:
        """Assessment ``assessment_id``'s detail as ``scope`` sees it (else
        :class:`NotFoundError`)."""
        live = queries.assessment_live_rows(self.store, assessment_id, scope)
        body = self._get(assessment_id, live)
        if body is None:
            record = queries.assessment_record(self.store, assessment_id, scope)
            body = assessment_detail_json(record)
            # Kept for a done one (before that, more than the live rows can change) whose
            # live rows did not change while it was read.
            if record.assessment.status is AssessmentStatus.DONE and live == (
                queries.assessment_live_rows(self.store, assessment_id, scope)
            ):
                self._put(assessment_id, live, body)
        return body

    def _get(self, assessment_id: int, live: tuple[Any, ...]) -> bytes | None:
        with self._lock:
            kept = self._kept.get(assessment_id)
            if kept is None or kept[0] != live:
                return None
            self._kept.move_to_end(assessment_id)
            return kept[1]

    def _put(self, assessment_id: int, live: tuple[Any, ...], body: bytes) -> None:
        with self._lock:
            self._kept[assessment_id] = (live, body)
            self._kept.move_to_end(assessment_id)
            while len(self._kept) > self.size:
                self._kept.popitem(last=False)


def _assessment_fields(assessment: Assessment | Row[Any]) -> dict[str, object]:
    base = f"{API_PREFIX}/assessments/{assessment.id}"
    return {
        "id": assessment.id,
        "status": assessment.status.value,
        "mission_id": assessment.mission_id,
        "vehicle_id": assessment.vehicle_id,
        "operator": assessment.operator,
        "created_at": assessment.created_at,
        "verdict": None if assessment.verdict is None else assessment.verdict.value,
        "risk": assessment.risk,
        "threshold": assessment.threshold,
        "success_probability": assessment.success_probability,
        "links": {"self": base, "geometry": f"{base}/geometry", "plot": f"{base}/plot.png"},
    }

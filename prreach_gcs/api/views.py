"""Store records as API schemas (one function per resource, with its links)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from pydantic import TypeAdapter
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
    "DetailCache",
    "DetailParts",
    "assessment_detail_json",
    "assessment_detail_parts",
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


@dataclass(frozen=True)
class DetailParts:
    """An assessment's encoded :class:`AssessmentDetail` but for what may change once it is
    done (its gain sets and ``artifacts_ready``): ``head`` up to them, ``tail`` after."""

    head: bytes
    tail: bytes


_GAIN_SET_LIST = TypeAdapter(list[GainSetSummary])


def assessment_detail_parts(record: queries.AssessmentRecord) -> DetailParts:
    """The parts of ``record``'s detail, its ``result`` document spliced in as stored (it is
    JSON already)."""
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
    )
    fields = detail.model_dump_json(include=_HEAD_FIELDS).encode()
    result = b"null" if record.result_json is None else record.result_json.encode()
    return DetailParts(fields[:-1] + b',"gain_sets":', b',"result":' + result + b"}")


# Those before the fields that may change (gain_sets, artifacts_ready) and result, the last
# three of the schema (a field added after them breaks the byte-identity test).
_HEAD_FIELDS = set(AssessmentDetail.model_fields) - {"gain_sets", "artifacts_ready", "result"}


def assessment_detail_json(parts: DetailParts, live: queries.AssessmentLive) -> bytes:
    """The :class:`AssessmentDetail` as served: ``parts`` with ``live``'s gain sets and
    artifacts (``result`` is last, as before the cache: clients see one document)."""
    gain_sets = [GainSetSummary.model_construct(**_gain_set_fields(g)) for g in live.gain_sets]
    ready = b"true" if live.artifacts_ready else b"false"
    return (
        parts.head
        + _GAIN_SET_LIST.dump_json(gain_sets)
        + b',"artifacts_ready":'
        + ready
        + parts.tail
    )


class DetailCache:
    """The :class:`DetailParts` of the ``size`` assessments read last, for done ones only
    (their parts never change); keyed by id and creation time, so a recreated database
    never serves another's."""

    def __init__(self, size: int = 256) -> None:
        self.size = size
        self._parts: OrderedDict[tuple[int, datetime], DetailParts] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._parts)

    def get(self, live: queries.AssessmentLive, assessment_id: int) -> DetailParts | None:
        if live.status is not AssessmentStatus.DONE:
            return None
        with self._lock:
            key = (assessment_id, live.created_at)
            parts = self._parts.get(key)
            if parts is not None:
                self._parts.move_to_end(key)
            return parts

    def put(self, record: queries.AssessmentRecord, parts: DetailParts) -> None:
        assessment = record.assessment
        if assessment.status is not AssessmentStatus.DONE:
            return
        with self._lock:
            self._parts[(assessment.id, assessment.created_at)] = parts
            while len(self._parts) > self.size:
                self._parts.popitem(last=False)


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

"""A real uvicorn on a free port over a seeded store, on SQLite and on PostgreSQL.

Two organisations, acme and globex, own one vehicle each with a mission, a vehicle assessment,
an API submission with its artifacts, a flight, events, a gain set and an assessment batch;
``OrgSeeds`` holds the ids.  Batches run on a real Dask cluster of one thread in this
process (a process cluster would cost seconds of start-up; tests/batch uses those).
``RecordingFleet`` stands in for the MAVLink links (the sim tests use the real ones): it records
the controls it is asked for, so a test can prove an unauthorised write did nothing.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field

import httpx
import pytest
from fastapi import FastAPI

from prreach_gcs.api import ApiSettings, create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.batch import local_client
from prreach_gcs.batch.runner import BatchRunner
from prreach_gcs.report.assessment import assessment_png
from prreach_gcs.service.contingencies import Action, CommandedContingency
from prreach_gcs.service.fleet import LiveState
from prreach_gcs.service.jobs import AssessmentQueue
from prreach_gcs.store import EventKind, GainOrigin, RiskRow, Store
from prreach_gcs.store.access import assign_vehicle, create_token
from prreach_gcs.store.submissions import (
    complete_assessment,
    queue_assessment,
    save_artifacts,
)

ORGS = ("acme", "globex")
PLAN_TEXT = '{"fileType": "Plan"}'  # content only: seeded records are never parsed
PNG = b"\x89PNG\r\n\x1a\n"
_names = itertools.count()


@dataclass
class RecordingFleet:
    """Every vehicle is linked; controls are recorded, not sent anywhere."""

    calls: list[tuple[str, int, object]] = field(default_factory=list)
    in_response: bool = False  # a hazard response under way

    def live(self, vehicle_id: int) -> LiveState:
        return LiveState(
            connected=True,
            armed=False,
            mode="AUTO.LOITER",
            position_wgs84=(39.95, -75.15, 12.0),
            hazards=(),
            arm_threshold=1e-3,
            assessing=False,
        )

    def set_arm_threshold(self, vehicle_id: int, threshold: float) -> bool:
        self.calls.append(("set_arm_threshold", vehicle_id, threshold))
        return True

    def reassess(self, vehicle_id: int) -> bool:
        self.calls.append(("reassess", vehicle_id, None))
        return True

    def command_contingency(self, vehicle_id: int, action: Action) -> CommandedContingency:
        self.calls.append(("command_contingency", vehicle_id, action))
        return CommandedContingency(action, command=21, result=0, accepted=True)

    def responding(self) -> bool:
        return self.in_response


@dataclass(frozen=True)
class OrgSeeds:
    vehicle: int
    mission: int
    assessment: int  # made by the vehicle's session
    submission: int  # made through the API, with geometry and plot
    flight: int
    event: int
    gain_set: int
    batch: int


def seed(store: Store) -> dict[str, OrgSeeds]:
    seeds = {}
    for number, org in enumerate(ORGS, start=1):
        vehicle = store.upsert_vehicle(f"udpin:127.0.0.1:14550#{number}", system_id=number)
        assign_vehicle(store, vehicle.id, org)
        mission = store.add_mission(PLAN_TEXT + " " * number, name=f"{org}.plan")
        rows = [RiskRow("wind", "person", 1e-5, leg=0), RiskRow("wind", "person", 1e-5)]
        figures = dict(
            risk=1e-5,
            success_probability=1 - 1e-5,
            verdict="accept",
            engine_version="test",
            result={"risk": 1e-5},
            risks=rows,
        )
        assessment = store.add_assessment(
            mission.id, vehicle_id=vehicle.id, threshold=1e-3, **figures
        )
        submitted = queue_assessment(store, mission.id, threshold=1e-3, operator=org)
        complete_assessment(store, submitted.id, **figures)
        geometry = {"type": "FeatureCollection", "features": []}
        save_artifacts(store, submitted.id, geometry=geometry, plot_png=PNG)
        flight = store.start_flight(vehicle.id, mission_id=mission.id)
        event = store.record_event(
            EventKind.CONNECTED, vehicle_id=vehicle.id, flight_id=flight.id, details={"n": 1}
        )
        gain_set = store.add_gain_set(
            [[0.0] * 12] * 4, origin=GainOrigin.OFFLINE, cause="wind", outcome="person",
            assessment_id=assessment.id, vehicle_id=vehicle.id, details={"verified": True},
        )  # fmt: skip
        batch = store.start_batch([(f"{org}.plan", mission.sha256, None)], operator=org)
        (item,) = batch.items
        store.finish_batch_item(item.id, verdict="accept", risk=1e-5, assessment_id=submitted.id)
        store.finish_batch(batch.id, "done")
        seeds[org] = OrgSeeds(
            vehicle.id, mission.id, assessment.id, submitted.id, flight.id, event.id,
            gain_set.id, batch.id,
        )  # fmt: skip
    return seeds


@dataclass
class Api:
    app: FastAPI
    store: Store
    server: ApiServer
    fleet: RecordingFleet
    seeds: dict[str, OrgSeeds]

    @property
    def url(self) -> str:
        return self.server.url

    def token(self, role: str, operator: str | None = None, **options) -> str:
        _, value = create_token(
            self.store, name=f"{role}-{next(_names)}", role=role, operator=operator, **options
        )
        return value

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {} if token is None else {"Authorization": f"Bearer {token}"}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30.0)


@pytest.fixture(
    scope="module",
    params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)],
)
def api(request, db_opener, tmp_path_factory) -> Iterator[Api]:
    """A seeded API with a recording fleet and a real assessment queue (module-wide)."""
    with db_opener(request.param, tmp_path_factory.mktemp("api")) as open_store:
        store = open_store()
        fleet = RecordingFleet()
        queue = AssessmentQueue(store, render_png=assessment_png)
        batches = BatchRunner(store, lambda: local_client(1, processes=False))
        app = create_app(ApiSettings(), store=store, fleet=fleet, queue=queue, batches=batches)
        server = ApiServer(app, "127.0.0.1", 0, access_log=True).start()  # logs checked
        try:
            yield Api(app, store, server, fleet, seed(store))
        finally:
            server.stop()
            queue.close()
            batches.close()

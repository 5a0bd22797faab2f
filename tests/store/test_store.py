"""The store against SQLite and PostgreSQL: round trips, restarts, threads, bad input."""

from __future__ import annotations

import threading
from datetime import UTC, datetime

import numpy as np
import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError, StatementError

from prreach_gcs.store import (
    EventKind,
    GainOrigin,
    GainStatus,
    NotFoundError,
    RiskRow,
    Verdict,
    create_store,
)
from prreach_gcs.store.database import database_url

PLAN_TEXT = '{"fileType": "Plan", "mission": {"items": []}}'


def populate(store):
    """One of everything, linked as the service links them; returns the ids."""
    vehicle = store.upsert_vehicle("udpin:0.0.0.0:14550#1", system_id=1, name="sim-0")
    mission = store.add_mission(PLAN_TEXT, name="philly_loop.plan")
    assessment = store.add_assessment(
        mission.id,
        vehicle_id=vehicle.id,
        risk=0.012,
        success_probability=0.988,
        threshold=0.02,
        verdict=Verdict.ACCEPT,
        engine_version="0.1.0",
        result={"legs": [{"risk": 0.004}, {"risk": 0.008}], "N": 50, "T": 25},
        risks=[
            RiskRow(cause="wind", outcome="person", risk=0.004, leg=0),
            RiskRow(cause="wind", outcome="person", risk=0.008, leg=1),
            RiskRow(cause="rotor", outcome="building", risk=0.01),
        ],
    )
    gains = np.arange(48, dtype=float).reshape(4, 12) / 7.0
    gain_set = store.add_gain_set(
        gains, origin=GainOrigin.OFFLINE, cause="wind", outcome="person", risk=0.003,
        assessment_id=assessment.id, vehicle_id=vehicle.id,
    )  # fmt: skip
    flight = store.start_flight(vehicle.id, mission_id=mission.id)
    store.record_event(
        EventKind.HAZARD_DETECTED,
        vehicle_id=vehicle.id,
        flight_id=flight.id,
        monotonic_s=123.25,
        details={"cause": "wind", "speed_m_s": 9.5},
    )
    store.set_gain_status(gain_set.id, GainStatus.VERIFIED, gain_id=7, details={"latency_s": 0.2})
    store.end_flight(flight.id)
    return vehicle.id, mission.id, assessment.id, gain_set.id, flight.id, gains


def test_everything_survives_a_restart(open_store):
    store = open_store()
    _, mission_id, assessment_id, gain_set_id, flight_id, gains = populate(store)
    store.dispose()

    reopened = open_store()
    assert [v.key for v in reopened.vehicles()] == ["udpin:0.0.0.0:14550#1"]
    mission = reopened.mission(mission_id)
    assert mission.content == PLAN_TEXT and len(mission.sha256) == 64

    assessment = reopened.assessment(assessment_id)
    assert assessment.verdict is Verdict.ACCEPT
    assert assessment.result["legs"][1]["risk"] == 0.008
    assert [(r.leg, r.cause, r.outcome, r.risk) for r in assessment.risks] == [
        (0, "wind", "person", 0.004),
        (1, "wind", "person", 0.008),
        (None, "rotor", "building", 0.01),
    ]
    assert reopened.latest_assessment(mission_id).id == assessment_id

    gain_set = reopened.gain_set(gain_set_id)
    assert np.array_equal(np.array(gain_set.matrix), gains)  # floats round-trip exactly
    assert (gain_set.status, gain_set.gain_id, gain_set.origin) == (
        GainStatus.VERIFIED,
        7,
        GainOrigin.OFFLINE,
    )
    assert gain_set.details == {"latency_s": 0.2}

    flight = reopened.flight(flight_id)
    assert flight.ended_at is not None and flight.ended_at.tzinfo is not None

    (event,) = reopened.events(flight_id=flight_id)
    assert event.kind is EventKind.HAZARD_DETECTED
    assert event.monotonic_s == 123.25
    assert event.wall_time.tzinfo is not None
    assert event.details["speed_m_s"] == 9.5


def test_reopening_creates_nothing_twice(open_store):
    populate(open_store())
    reopened = open_store()  # create_all on an existing schema must keep the rows
    assert len(reopened.missions()) == 1
    assert len(reopened.events()) == 1


def test_same_mission_content_is_stored_once(store):
    first = store.add_mission(PLAN_TEXT)
    again = store.add_mission(PLAN_TEXT, name="other name")
    other = store.add_mission(PLAN_TEXT + " ")
    assert first.id == again.id != other.id
    assert store.mission_by_sha256(first.sha256).id == first.id
    assert store.mission_by_sha256("0" * 64) is None


def test_vehicle_upsert_keeps_one_row_per_key(store):
    first = store.upsert_vehicle("udpin:0.0.0.0:14550#1", system_id=1)
    second = store.upsert_vehicle("udpin:0.0.0.0:14550#1", system_id=1, name="renamed")
    assert first.id == second.id
    assert second.last_seen_at >= first.last_seen_at
    assert [v.name for v in store.vehicles()] == ["renamed"]


def test_events_filter_and_page(store):
    vehicle = store.upsert_vehicle("v1", system_id=1)
    kinds = [EventKind.CONNECTED, EventKind.ASSESSED, EventKind.ARM_DENIED, EventKind.DISCONNECTED]
    ids = [store.record_event(kind, vehicle_id=vehicle.id).id for kind in kinds]
    assert [e.kind for e in store.events(vehicle_id=vehicle.id)] == kinds
    assert [e.id for e in store.events(after_id=ids[1])] == ids[2:]
    assert [e.kind for e in store.events(kinds=["arm_denied"])] == [EventKind.ARM_DENIED]
    assert len(store.events(limit=2)) == 2
    monotonic = [e.monotonic_s for e in store.events()]
    assert monotonic == sorted(monotonic)


def test_gain_sets_filter_by_owner(store):
    vehicle = store.upsert_vehicle("v1", system_id=1)
    flight = store.start_flight(vehicle.id)
    matrix = np.zeros((4, 12))
    store.add_gain_set(matrix, origin="baseline", cause="none")
    online = store.add_gain_set(matrix, origin="online", cause="rotor", flight_id=flight.id)
    assert [g.id for g in store.gain_sets(flight_id=flight.id)] == [online.id]
    assert len(store.gain_sets()) == 2


@pytest.mark.parametrize(
    ("matrix", "pattern"),
    [(np.zeros((4, 11)), r"shape \(4, 12\), got \(4, 11\)"), (np.full((4, 12), np.nan), "finite")],
)
def test_bad_gain_matrix_is_refused(store, matrix, pattern):
    with pytest.raises(ValueError, match=pattern):
        store.add_gain_set(matrix, origin="offline", cause="wind")


def test_unknown_enum_values_and_ids_are_refused(store):
    with pytest.raises(ValueError, match="'landed'"):
        store.record_event("landed")
    with pytest.raises(ValueError):
        store.add_gain_set(np.zeros((4, 12)), origin="guessed", cause="wind")
    with pytest.raises(NotFoundError, match="no gain_sets row with id 999"):
        store.set_gain_status(999, GainStatus.FAILED)
    with pytest.raises(NotFoundError, match="no missions row"):
        store.mission(42)


def test_naive_datetimes_are_refused(store):
    vehicle = store.upsert_vehicle("v1", system_id=1)
    flight = store.start_flight(vehicle.id)
    with pytest.raises(StatementError, match="naive datetime"):
        store.end_flight(flight.id, ended_at=datetime(2026, 1, 1))
    store.end_flight(flight.id, ended_at=datetime(2026, 1, 1, tzinfo=UTC))
    assert store.flight(flight.id).ended_at == datetime(2026, 1, 1, tzinfo=UTC)


def test_foreign_keys_are_enforced(store):
    with pytest.raises(IntegrityError, match=r"(?i)foreign key"):
        store.start_flight(vehicle_id=12345)


def test_concurrent_writers_lose_nothing(store):
    vehicle = store.upsert_vehicle("v1", system_id=1)
    errors: list[BaseException] = []

    def writer(thread: int) -> None:
        try:
            for n in range(25):
                store.record_event(
                    EventKind.SOLVE_FINISHED, vehicle_id=vehicle.id, details={"t": thread, "n": n}
                )
                store.upsert_vehicle(f"thread-{thread}", system_id=thread)
        except BaseException as error:  # surfaced by the assertion below
            errors.append(error)

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    seen = {(e.details["t"], e.details["n"]) for e in store.events(vehicle_id=vehicle.id)}
    assert seen == {(t, n) for t in range(8) for n in range(25)}
    assert len(store.vehicles()) == 9


def test_sqlite_runs_in_wal_mode(tmp_path):
    store = create_store(f"sqlite:///{tmp_path / 'wal.db'}")
    with store.engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    store.dispose()


def test_sqlite_refuses_a_schema(tmp_path):
    with pytest.raises(ValueError, match="SQLite has no schemas"):
        create_store(f"sqlite:///{tmp_path / 'x.db'}", schema="s")


@pytest.mark.postgres
def test_postgres_tables_live_in_the_test_schema(postgres_store):
    store = postgres_store
    schema = store.engine.get_execution_options()["schema_translate_map"][None]
    with store.engine.connect() as connection:
        tables = connection.execute(
            text("SELECT table_name FROM information_schema.tables WHERE table_schema = :s"),
            {"s": schema},
        ).scalars()
        assert {"events", "gain_sets", "assessments"} <= set(tables)


def test_a_bare_path_is_an_sqlite_file(tmp_path):
    path = tmp_path / "records.db"
    assert database_url(str(path)) == f"sqlite:///{path}"
    assert database_url("postgresql+psycopg://u@h/db") == "postgresql+psycopg://u@h/db"
    store = create_store(str(path))
    store.upsert_vehicle("udpin:0.0.0.0:14550#1", system_id=1)
    assert path.is_file()
    store.engine.dispose()
    again = create_store(str(path))
    assert [v.system_id for v in again.vehicles()] == [1]


def test_flights_left_open_are_closed_at_their_last_event(store):
    vehicle = store.upsert_vehicle("udpin:x#1", system_id=1)
    other = store.upsert_vehicle("udpin:x#2", system_id=2)
    open_one = store.start_flight(vehicle.id)
    store.record_event("connected", vehicle_id=vehicle.id, flight_id=open_one.id)
    last = store.record_event("disconnected", vehicle_id=vehicle.id)
    elsewhere = store.start_flight(other.id)
    (closed,) = store.close_open_flights(vehicle.id)
    assert closed.id == open_one.id and store.flight(open_one.id).ended_at == last.wall_time
    assert store.flight(elsewhere.id).ended_at is None  # another vehicle's flight is its own
    assert store.close_open_flights(vehicle.id) == []
    mission = store.add_mission("QGC WPL 110\n", file_format="wpl")
    later = store.add_mission("QGC WPL 110\n0\t1\n", file_format="wpl")
    store.set_flight_mission(elsewhere.id, mission.id)
    store.set_flight_mission(elsewhere.id, later.id)
    assert store.flight(elsewhere.id).mission_id == mission.id

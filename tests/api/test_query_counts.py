"""Listing vehicles costs a fixed number of SQL statements, however many vehicles there are
(SELECTs counted with SQLAlchemy's cursor events, over real HTTP), and each vehicle still shows its
own active gain set and risk-to-go."""

from __future__ import annotations

import httpx
import pytest
from sqlalchemy import event

from prreach_gcs.api import create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.store import EventKind, GainOrigin, GainStatus, Store
from prreach_gcs.store.access import create_token

MATRIX = [[0.0] * 12] * 4


def add_vehicles(store: Store, first: int, count: int) -> None:
    """``count`` vehicles, each with two verified gain sets and two risk-to-go events (the
    later ones are the ones shown)."""
    for system_id in range(first, first + count):
        vehicle = store.upsert_vehicle(f"udpin:127.0.0.1:14550#{system_id}", system_id=system_id)
        for n in range(2):
            gain_set = store.add_gain_set(MATRIX, origin=GainOrigin.ONLINE, cause="wind",
                                          vehicle_id=vehicle.id)  # fmt: skip
            store.set_gain_status(gain_set.id, GainStatus.VERIFIED, gain_id=100 * system_id + n)
            store.record_event(EventKind.RISK_TO_GO, vehicle_id=vehicle.id,
                               details={"cause": "wind", "after": system_id + n / 10})  # fmt: skip


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def served(request, db_opener, tmp_path):
    with db_opener(request.param, tmp_path) as open_store:
        store = open_store()
        server = ApiServer(create_app(store=store), "127.0.0.1", 0).start()
        try:
            yield store, server.url
        finally:
            server.stop()


def selects_to_list(store: Store, client: httpx.Client) -> tuple[int, list[dict]]:
    executed: list[str] = []

    def count(conn, cursor, statement, parameters, context, executemany) -> None:
        if statement.lstrip().upper().startswith("SELECT"):  # not BEGIN / COMMIT
            executed.append(statement)

    event.listen(store.engine, "before_cursor_execute", count)
    try:
        response = client.get("/api/v1/vehicles", params={"limit": 100})
    finally:
        event.remove(store.engine, "before_cursor_execute", count)
    assert response.status_code == 200, response.text
    return len(executed), response.json()["items"]


def test_listing_vehicles_costs_the_same_statements_for_1_or_12(served):
    store, url = served
    _, token = create_token(store, name="faa", role="regulator")
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"}) as client:
        assert client.get("/api/v1/me").status_code == 200  # the token's record is known
        add_vehicles(store, 1, 1)
        one, items = selects_to_list(store, client)
        add_vehicles(store, 2, 11)
        twelve, items = selects_to_list(store, client)
    assert len(items) == 12
    # The page, gain sets and risk-to-go events; the token's row is read below SQLAlchemy
    # (store.raw), unseen by its cursor events, once its record is known.
    assert twelve == one <= 3
    for item in items:
        system_id = item["system_id"]
        assert item["active_gain_set"]["gain_id"] == 100 * system_id + 1
        assert item["risk_to_go"]["after"] == pytest.approx(system_id + 0.1)

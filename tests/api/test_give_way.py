"""While a hazard response is under way, the API holds new requests (for at most its
``give_way_s``), and serves them once the response is over."""

from __future__ import annotations

import threading
import time

from prreach_gcs.api import create_app
from prreach_gcs.api.server import ApiServer
from prreach_gcs.api.settings import ApiSettings
from tests.api.conftest import RecordingFleet


def timed_get(client, path: str) -> tuple[int, float]:
    started = time.monotonic()
    return client.get(path).status_code, time.monotonic() - started


def test_requests_wait_until_the_response_is_over(api):
    token = api.token("regulator")
    with api.client(token) as client:
        assert timed_get(client, "/api/v1/vehicles")[0] == 200
        api.fleet.in_response = True
        threading.Timer(0.3, lambda: setattr(api.fleet, "in_response", False)).start()
        status, waited_s = timed_get(client, "/api/v1/vehicles")
        assert status == 200 and 0.25 <= waited_s < 0.9  # give_way_s is 1 s
        status, waited_s = timed_get(client, "/healthz")
        assert status == 200 and waited_s < 0.2  # the response is over


def test_a_response_that_lasts_holds_a_request_only_give_way_s(api):
    fleet = RecordingFleet(in_response=True)
    app = create_app(ApiSettings(give_way_s=0.2), store=api.store, fleet=fleet)
    server = ApiServer(app, "127.0.0.1", 0).start()
    try:
        with api.client() as client:
            client.base_url = server.url
            waits = [timed_get(client, "/healthz") for _ in range(3)]
    finally:
        server.stop()
    assert all(status == 200 and 0.18 <= waited_s < 0.6 for status, waited_s in waits)

"""The service's errors become RFC 9457 problems with their statuses; nothing leaks a traceback."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from prreach_gcs.api.problems import PROBLEM_JSON, RETRY_AFTER_S, install_problem_handlers
from prreach_gcs.service.errors import (
    BadInputError,
    BusyError,
    ConflictError,
    NotFoundError,
    ServiceError,
)


@pytest.mark.parametrize(
    ("error", "status"),
    [
        (BadInputError("threshold must be in (0, 1)"), 422),
        (NotFoundError("no mission 7"), 404),
        (ConflictError("vehicle 3 is being assessed"), 409),
        (BusyError("the worker queue is full"), 503),
        (ServiceError("the worker pool is gone"), 500),
        (RuntimeError("boom: /secret/path"), 500),
    ],
)
def test_errors_answer_as_problems(error, status):
    app = FastAPI()
    install_problem_handlers(app)

    @app.get("/fail")
    def fail():
        raise error

    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/fail")
    assert response.status_code == status
    assert response.headers["content-type"] == PROBLEM_JSON
    problem = response.json()
    assert problem["status"] == status
    assert response.headers.get("retry-after") == (str(RETRY_AFTER_S) if status == 503 else None)
    if isinstance(error, ServiceError) and status != 500:
        assert problem["detail"] == str(error)
    else:
        assert "Traceback" not in response.text and "/secret" not in response.text

"""Schemathesis over the live OpenAPI document: no 5xx, every response as documented.

Bounded (a few examples per operation, derandomised) so the run stays well under a minute.
The event stream is left out: it never ends, so there is no response to validate (its own
tests cover it).  The operations are driven with Hypothesis directly: schemathesis's pytest
loader (``from_fixture``) reads a private attribute that pytest 9 no longer has.
"""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]
EXAMPLES_PER_OPERATION = 10


def test_api_matches_its_openapi_document(api):
    schema = schemathesis.openapi.from_url(f"{api.url}/api/v1/openapi.json")
    headers = {"Authorization": f"Bearer {api.token('operator', 'acme')}"}
    operations = [result.ok() for result in schema.get_all_operations()]
    checked = []
    for operation in operations:
        if operation.path == "/api/v1/events/stream":
            continue

        @given(case=operation.as_strategy())
        @settings(
            max_examples=EXAMPLES_PER_OPERATION,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def check(case):
            case.call_and_validate(base_url=api.url, headers=headers, checks=CHECKS)

        check()
        checked.append(f"{operation.method.upper()} {operation.path}")
    assert len(checked) >= 18, checked

"""Tokens: the CLI's contract, revocation and expiry at once, values never stored or logged."""

from __future__ import annotations

import logging
import subprocess
import sys
import time

import pytest
from sqlalchemy import inspect, text

from prreach_gcs.cli import main
from prreach_gcs.store.access import TOKEN_PREFIX, hash_token, revoke_token, tokens


def test_token_create_prints_the_token_once_as_the_last_line(tmp_path, capsys):
    db = f"sqlite:///{tmp_path / 'tokens.db'}"
    assert main(["token", "create", "--db", db, "--role", "operator", "--name", "ops",
                 "--operator", "acme", "--expires-days", "30"]) == 0  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    token = lines[-1]
    assert token.startswith(TOKEN_PREFIX) and len(token) - len(TOKEN_PREFIX) >= 43  # 256 bits
    assert sum(token in line for line in lines) == 1
    assert main(["token", "list", "--db", db]) == 0
    listing = capsys.readouterr().out
    assert "ops" in listing and "acme" in listing and token not in listing
    assert main(["token", "revoke", "--db", db, "ops"]) == 0
    assert "revoked" in capsys.readouterr().out
    assert main(["token", "list", "--db", db]) == 0
    assert "revoked" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--role", "operator", "--name", "x"], "needs --operator"),
        (["--role", "regulator", "--name", "x", "--operator", "acme"], "drop --operator"),
        (["--role", "admin", "--name", "x", "--expires-days", "0"], "must be positive"),
    ],
)
def test_token_create_refuses_bad_options_in_one_line(tmp_path, capsys, argv, message):
    db = f"sqlite:///{tmp_path / 'tokens.db'}"
    assert main(["token", "create", "--db", db, *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_token_name_is_unique_and_revoking_an_unknown_one_fails(tmp_path, capsys):
    db = f"sqlite:///{tmp_path / 'tokens.db'}"
    assert main(["token", "create", "--db", db, "--role", "admin", "--name", "root"]) == 0
    assert main(["token", "create", "--db", db, "--role", "admin", "--name", "root"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["token", "revoke", "--db", db, "nobody"]) == 2


def test_revocation_takes_effect_at_once(api):
    token = api.token("regulator")
    with api.client(token) as client:
        assert client.get("/api/v1/vehicles").status_code == 200
        revoke_token(api.store, _name_of(api, token))
        response = client.get("/api/v1/vehicles")
    assert response.status_code == 401
    assert response.headers["www-authenticate"].startswith("Bearer")
    assert response.headers["content-type"] == "application/problem+json"


# Another process (``prreach-gcs token revoke`` on the same database): the lookup caches nothing.
REVOKE = """
import sys
from prreach_gcs.store import Store, make_engine
from prreach_gcs.store.access import revoke_token
url, schema, name = sys.argv[1:]
engine = make_engine(url, schema=schema or None)
revoke_token(Store(engine), name)
engine.dispose()
"""


def test_a_revocation_by_another_process_takes_effect_on_the_next_request(api):
    token = api.token("regulator")
    engine = api.store.engine
    url = engine.url.render_as_string(hide_password=False)
    schema = (engine.get_execution_options().get("schema_translate_map") or {}).get(None)
    with api.client(token) as client:
        for _ in range(3):  # the token has been looked up, and accepted, before
            assert client.get("/api/v1/vehicles").status_code == 200
        subprocess.run([sys.executable, "-c", REVOKE, url, schema or "", _name_of(api, token)],
                       check=True, timeout=120)  # fmt: skip
        assert client.get("/api/v1/vehicles").status_code == 401


def test_a_revoked_token_ends_its_event_stream(api):
    token = api.token("regulator")
    with api.client(token) as client, client.stream("GET", "/api/v1/events/stream") as stream:
        assert stream.status_code == 200
        revoke_token(api.store, _name_of(api, token))
        started = time.monotonic()
        for _ in stream.iter_lines():
            pass  # the server ends the stream
    assert time.monotonic() - started < 10


def test_expiry_takes_effect_at_once(api):
    token = api.token("regulator", expires_days=1.5 / 86400)  # 1.5 s
    with api.client(token) as client:
        assert client.get("/api/v1/vehicles").status_code == 200
        time.sleep(1.6)
        assert client.get("/api/v1/vehicles").status_code == 401


def test_token_values_never_reach_the_logs_or_the_database(api, caplog):
    caplog.set_level(logging.DEBUG)
    tokens = [api.token("operator", "acme"), api.token("regulator"), api.token("admin")]
    for token in tokens:
        with api.client(token) as client:
            client.get("/api/v1/vehicles")
            client.put(f"/api/v1/vehicles/{api.seeds['acme'].vehicle}/arm-threshold",
                       json={"threshold": 1e-3})  # fmt: skip
            client.get("/api/v1/nowhere")
    logged = caplog.text
    assert "GET /api/v1/vehicles" in logged  # the access log is among what was captured
    dumped = _dump_database(api.store)
    for token in tokens:
        assert token not in logged
        assert token not in dumped
        assert token[len(TOKEN_PREFIX) :] not in dumped


def _name_of(api, value: str) -> str:
    return next(t.name for t in tokens(api.store) if t.token_sha256 == hash_token(value))


def _dump_database(store) -> str:
    """Every row of every table of the store (in its PostgreSQL schema, if any), as text."""
    schema = store.engine.get_execution_options().get("schema_translate_map", {}).get(None)
    prefix = "" if schema is None else f'"{schema}".'
    rows = []
    with store.engine.connect() as connection:
        for table in inspect(connection).get_table_names(schema=schema):
            query = text(f'SELECT * FROM {prefix}"{table}"')
            rows += [repr(tuple(row)) for row in connection.execute(query)]
    assert len(rows) > 20  # the seeded tables, the tokens and the audit log
    return "\n".join(rows)

"""Every bad argument, path, URL and port is a one-line error with a non-zero exit code,
reported before any verdict is printed (issue 12)."""

from __future__ import annotations

from pathlib import Path

import pytest

from prreach_gcs.cli import main

ROOT = Path(__file__).resolve().parents[2]
SAFE = str(ROOT / "missions" / "independence-mall-hop.waypoints")
FAST = ["--no-gains", "--period-steps", "20", "--horizon", "10"]
# Nothing listens on TCP port 1 of the loopback: the connection is refused at once.
UNREACHABLE_PG = "postgresql+psycopg://nobody@127.0.0.1:1/test"


def _one_line_error(capsys, argv: list[str], pattern: str) -> None:
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.out == "", "nothing (no verdict) on stdout"
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err, captured.err
    assert pattern in captured.err, captured.err


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        (["--json", "/nonexistent/dir/x.json"], "--json /nonexistent/dir/x.json: directory"),
        (["--plot", "/nonexistent/dir/x.png"], "--plot /nonexistent/dir/x.png: directory"),
        (["--plot", "/"], "--plot /: is a directory"),
        (["--db", "notaurl://x"], "--db 'notaurl://x' is not a database URL"),
        (["--db", UNREACHABLE_PG], "cannot open the database postgresql+psycopg://nobody@"),
    ],
)
def test_assess_refuses_bad_outputs_before_the_verdict(capsys, extra, pattern):
    _one_line_error(capsys, ["assess", SAFE, *FAST, *extra], pattern)


def test_solve_refuses_a_horizon_that_cannot_fit_in_memory(capsys):
    _one_line_error(
        capsys, ["solve", "--horizon", "100000"], "horizon 100000 is over the limit of 500"
    )


def test_reproduce_refuses_a_file_as_its_output_directory(capsys, tmp_path):
    target = tmp_path / "passwd"
    target.write_text("root:x:0:0\n")
    _one_line_error(capsys, ["reproduce", "--out", str(target)], "exists and is not a directory")
    assert target.read_text() == "root:x:0:0\n"


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        (["--mavlink", "udpin:127.0.0.1:99999"], "port 99999 is outside 0..65535"),
        (["--deadline", "-1"], "response_deadline_s must be a positive number, got -1.0"),
        (["--deadline", "nan"], "response_deadline_s must be a positive number, got nan"),
        (["--sysid", "999"], "system id must be 1..255"),
        (["--workers", "0"], "--workers must be 1..32, got 0"),
        (["--workers", "33"], "--workers must be 1..32, got 33"),
        (["--db", "notaurl://x"], "--db 'notaurl://x' is not a database URL"),
    ],
)
def test_serve_refuses_bad_arguments(capsys, tmp_path, extra, pattern):
    # Every case fails before a socket is bound (the bad URL comes first).
    argv = ["serve", "--db", str(tmp_path / "s.db"), "--duration", "3", *extra,
            "--mavlink", "udpin:127.0.0.1:9"]  # fmt: skip
    _one_line_error(capsys, argv, pattern)


def test_sim_refuses_a_negative_instance(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["sim", "--instance", "-5"])
    assert exit_info.value.code == 2
    assert "instance must be 0..254, got '-5'" in capsys.readouterr().err


def test_sim_refuses_an_empty_signing_key_file(tmp_path, caplog):
    empty = tmp_path / "empty.key"
    empty.touch(mode=0o600)
    assert main(["sim", "--signing-key", str(empty), "--duration", "0.1"]) == 2
    assert f"signing key {empty}: expected 32 raw bytes or 64 hex digits" in caplog.text


def test_serve_names_a_missing_or_readable_signing_key(capsys, tmp_path):
    argv = ["serve", "--db", str(tmp_path / "s.db"), "--duration", "3"]
    missing = tmp_path / "missing.key"
    _one_line_error(capsys, [*argv, "--signing-key", str(missing)],
                    f"signing key {missing}: No such file or directory")  # fmt: skip
    readable = tmp_path / "open.key"
    readable.write_text("ab" * 32)
    readable.chmod(0o644)
    _one_line_error(capsys, [*argv, "--signing-key", str(readable)],
                    f"permissions 0644 let others read it; run chmod 600 {readable}")  # fmt: skip
    _one_line_error(capsys, [*argv, "--signing-key", f"udpin:1.2.3.4:5={readable}"],
                    "udpin:1.2.3.4:5 is not one of the --mavlink links")  # fmt: skip

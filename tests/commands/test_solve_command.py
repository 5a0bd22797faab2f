"""``prreach-gcs solve``: exit codes, messages, and JSON that a third party can re-verify."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import shapely

from prreach_gcs.maps.registry import DATA_ENV


def run_solve(*args: str, data_dir=None, cwd=None) -> subprocess.CompletedProcess:
    """``prreach-gcs solve`` in a fresh process, with ``data_dir`` as its data directory (none
    by default: the package's embedded maps)."""
    env = {k: v for k, v in os.environ.items() if k != DATA_ENV}
    if data_dir is not None:
        env[DATA_ENV] = str(data_dir)
    command = [sys.executable, "-m", "prreach_gcs.cli", "solve", *args]
    return subprocess.run(
        command, capture_output=True, text=True, timeout=300, check=False, env=env, cwd=cwd
    )


def independent_exact_step_risks(result: dict) -> np.ndarray:
    """Re-derive the exact step risks from the JSON alone (numpy + shapely, not our engine)."""
    problem = result["problem"]
    A, B, Bw = (np.array(problem[k]) for k in ("A", "B", "Bw"))
    D = A - B @ np.array(result["K"])
    N = problem["disturbance_model"]["model_steps_per_gust"]  # one gust held N model steps
    phi = np.linalg.matrix_power(D, N)
    gamma = sum(np.linalg.matrix_power(D, i) for i in range(N)) @ Bw
    X0 = problem["X0"]
    c, G = np.array(X0["center"]), np.array(X0["generators"]).T
    W = problem["W"]
    grid = problem["map"]
    values = np.array(grid["values"])
    xmin, xmax, ymin, ymax = grid["extent"]
    ny, nx = values.shape
    xs, ys = np.linspace(xmin, xmax, nx + 1), np.linspace(ymin, ymax, ny + 1)
    ref = np.array(problem["reference_xy"])
    risks = []
    for k in range(1, problem["horizon"] + 1):
        c = phi @ c
        G = phi @ G
        if W is not None:
            c = c + gamma @ np.array(W["center"])
            G = np.hstack([G, gamma @ np.array(W["generators"]).T])
        points = None
        if G.shape[1] <= 12:
            corners = np.array(np.meshgrid(*[[-1, 1]] * G.shape[1])).reshape(G.shape[1], -1).T
            points = c[:2] + ref[k] + corners @ G[:2].T
        if points is None:  # too many generators to enumerate: hull of the signed-sum walk
            from prreach_gcs.engine.zonotope import zonotope_polygon

            footprint = shapely.Polygon(zonotope_polygon(c[:2] + ref[k], G[:2]))
        else:
            footprint = shapely.MultiPoint(points).convex_hull
        integral = sum(
            values[iy, ix]
            * footprint.intersection(shapely.box(xs[ix], ys[iy], xs[ix + 1], ys[iy + 1])).area
            for iy in range(ny)
            for ix in range(nx)
        )
        risks.append(integral / footprint.area)
    return np.array(risks)


@pytest.mark.parametrize(
    ("cause", "outcome"), [("rotor", "person"), ("sensor", "building"), ("wind", "person")]
)
def test_solve_json_is_self_contained_and_reverifies(tmp_path, cause, outcome):
    out = tmp_path / "result.json"
    done = run_solve("--cause", cause, "--outcome", outcome, "--json", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "constraints hold True | stable True" in done.stdout
    result = json.loads(out.read_text())
    for key in (
        "problem",
        "K_lqr",
        "K",
        "thresholds",
        "lqr",
        "prr",
        "solve_time_s",
        "iterations",
        "constraints_hold",
        "stable",
    ):
        assert key in result
    for key in ("step_risk", "step_risk_exact", "risk", "risk_exact", "final_distance"):
        assert key in result["prr"] and key in result["lqr"]
    assert result["constraints_hold"] and result["stable"]
    assert result["prr"]["risk"] <= result["lqr"]["risk"]
    # Verified means on the exact map, against thresholds computed on it (issue 11).
    tolerance = result["verification"]["rounding_tolerance"]
    exact = np.array(result["steps"]["exact_risk"])
    assert np.all(exact <= np.array(result["thresholds"]) + tolerance)
    rederived = independent_exact_step_risks(result)
    np.testing.assert_allclose(rederived, result["prr"]["step_risk_exact"], rtol=1e-8, atol=1e-12)
    # The per-step exact margins, and the claim they support, follow from the JSON alone.
    np.testing.assert_allclose(
        result["steps"]["exact_margin"], np.array(result["thresholds"]) - rederived, atol=1e-12
    )
    assert result["claim"] == "meets_thresholds" and result["verification"]["on"] == "exact map"


def test_solve_json_to_stdout_keeps_summary_on_stderr():
    done = run_solve("--cause", "rotor", "--online-from", "12", "--json", "-")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["mode"] == "online" and result["problem"]["horizon"] == 13
    assert "PRR-online" in done.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--map", "no-such-map.npz"], "no-such-map.npz"),
        (["--online-from", "99"], "online start step must be in"),
        (["--horizon", "0"], "horizon"),
    ],
)
def test_bad_input_gives_a_one_line_error(args, message):
    done = run_solve(*args)
    assert done.returncode == 2
    assert message in done.stderr and "Traceback" not in done.stderr


def test_solve_uses_the_data_dir_when_given(data_dir, tmp_path):
    with_csv = run_solve("--json", "-", data_dir=data_dir)
    embedded = run_solve("--json", "-")
    assert with_csv.returncode == embedded.returncode == 0, with_csv.stderr + embedded.stderr
    grids = [json.loads(done.stdout)["problem"]["map"] for done in (with_csv, embedded)]
    assert grids[0]["values"] == grids[1]["values"] and grids[0]["name"] == "paper"
    empty = run_solve(data_dir=tmp_path)
    assert empty.returncode == 2 and "pop_density.csv: no such file" in empty.stderr


def test_solve_on_the_philadelphia_conops_uses_its_city_settings(data_dir):
    done = run_solve("--conops", "philadelphia", "--cause", "wind", "--outcome", "person",
                     "--online-from", "5", "--json", "-", data_dir=data_dir)  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    problem = result["problem"]
    assert problem["conops"] == "philadelphia" and problem["map"]["name"] == "philadelphia"
    assert problem["risk_period_steps"] == 240 and problem["decay_rate_per_s"] == 0.02
    assert result["verified"] and result["within_fit_domain"]
    assert result["prr"]["risk"] <= result["lqr"]["risk"]


def test_the_philadelphia_conops_refuses_another_map():
    done = run_solve("--conops", "philadelphia", "--map", "default")
    assert done.returncode == 2 and "drop --map" in done.stderr

"""``prreach-gcs reproduce`` end to end on the paper's grids (two trials, the package's embedded
copy), and its helpers."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from prreach_gcs.cli import main
from prreach_gcs.experiments.reproduce import trial_draws
from prreach_gcs.maps.registry import DATA_ENV
from prreach_gcs.scenarios.settings import scenario
from sim.harness import run_in_group

CAUSES = ("rotor", "sensor", "wind")
OUTCOMES = ("person", "building")


def reproduce(cwd: Path, name: str, data_dir: Path | None = None) -> Path:
    """``prreach-gcs reproduce --map NAME --trials 2`` in a fresh process in ``cwd``, with
    ``data_dir`` as its data directory (none: the package's own data); its output directory."""
    env = {k: v for k, v in os.environ.items() if k != DATA_ENV}
    if data_dir is not None:
        env[DATA_ENV] = str(data_dir)
    command = [sys.executable, "-m", "prreach_gcs.cli", "reproduce", "--map", name]
    done = run_in_group([*command, "--trials", "2", "--workers", "1"], timeout_s=280, cwd=cwd,
                        env=env)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return cwd / "reproduction"  # the default --out


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> Path:
    """The command as a new user types it: no data directory, default output directory."""
    return reproduce(tmp_path_factory.mktemp("paper"), "paper")


@pytest.fixture(scope="module")
def philadelphia_run(tmp_path_factory, data_dir) -> Path:
    return reproduce(tmp_path_factory.mktemp("philadelphia"), "philadelphia", data_dir)


def assert_results_complete(results: dict) -> None:
    for cause in CAUSES:
        for outcome in OUTCOMES:
            assert {"risk_reduction_pct", "distance_increase_pct"} <= set(
                results["offline"][cause][outcome]
            )
            assert {
                "offline_risk_reduction_pct",
                "online_risk_reduction_pct",
                "offline_distance_increase_pct",
                "online_distance_increase_pct",
            } <= set(results["online"][cause][outcome])
            assert set(results["runtime_s"][cause][outcome]) == {"mean", "max", "std"}


def assert_prr_never_riskier_than_its_fallback(results: dict) -> None:
    for cause in CAUSES:
        for outcome in OUTCOMES:
            offline = results["offline"][cause][outcome]
            # The guarantee is on the exact map (issue 11), so is the comparison.
            assert offline["prr_risk_exact"] <= offline["lqr_risk_exact"] * (1 + 1e-9)
            online = results["online"][cause][outcome]
            assert online["mean_online_risk_to_go_exact"] <= online[
                "mean_offline_risk_to_go_exact"
            ] * (1 + 1e-9)
            assert online["mean_offline_risk_to_go"] <= online["mean_lqr_risk_to_go"] * (1 + 1e-9)


def test_writes_results_tables_and_figures(paper_run):
    assert_results_complete(json.loads((paper_run / "results.json").read_text())["paper"])
    tables = (paper_run / "tables.md").read_text()
    assert "Table I" in tables and "Table II" in tables and "Table III" in tables
    assert "23.55" in tables  # the paper's figure beside ours
    for name in ("fig1_paper.png", "fig2_paper.png"):
        assert (paper_run / name).stat().st_size > 20_000


def test_prr_is_never_riskier_than_its_fallback(paper_run):
    assert_prr_never_riskier_than_its_fallback(
        json.loads((paper_run / "results.json").read_text())["paper"]
    )


def test_philadelphia_reproduction_on_the_real_maps(philadelphia_run):
    results = json.loads((philadelphia_run / "results.json").read_text())
    assert set(results) == {"philadelphia"}
    assert_results_complete(results["philadelphia"])
    assert_prr_never_riskier_than_its_fallback(results["philadelphia"])
    for name in ("fig1_philadelphia.png", "fig2_philadelphia.png"):
        assert (philadelphia_run / name).stat().st_size > 20_000


def test_trial_draws_are_reproducible_and_inside_x0():
    sc = scenario("paper")
    first, again = trial_draws(sc, 50, seed=7), trial_draws(sc, 50, seed=7)
    starts = np.array([start for start, _ in first])
    assert np.array_equal(starts, np.array([start for start, _ in again]))
    assert np.all(np.abs(starts - np.array(sc.conops.start_xy)) <= sc.conops.initial_half_width)
    onsets = [onset for _, onset in first]
    assert min(onsets) >= 1 and max(onsets) <= sc.horizon - 1


def test_bad_trials_rejected(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--trials", "0"]) == 2
    assert "--trials must be at least 1" in capsys.readouterr().err

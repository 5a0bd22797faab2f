"""``prreach-gcs reproduce`` end to end on the paper's grids (two trials), and its helpers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from prreach_gcs.cli import main
from prreach_gcs.experiments.reproduce import trial_draws
from prreach_gcs.scenarios.settings import scenario

CAUSES = ("rotor", "sensor", "wind")
OUTCOMES = ("person", "building")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory, data_dir):
    out = tmp_path_factory.mktemp("reproduce")
    code = main(
        ["reproduce", "--out", str(out), "--trials", "2", "--map", "paper", "--workers", "1"]
    )
    return code, out


def test_writes_results_tables_and_figures(paper_run):
    code, out = paper_run
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    paper = results["paper"]
    for cause in CAUSES:
        for outcome in OUTCOMES:
            assert {"risk_reduction_pct", "distance_increase_pct"} <= set(
                paper["offline"][cause][outcome]
            )
            assert {
                "offline_risk_reduction_pct",
                "online_risk_reduction_pct",
                "offline_distance_increase_pct",
                "online_distance_increase_pct",
            } <= set(paper["online"][cause][outcome])
            assert set(paper["runtime_s"][cause][outcome]) == {"mean", "max", "std"}
    tables = (out / "tables.md").read_text()
    assert "Table I" in tables and "Table II" in tables and "Table III" in tables
    assert "23.55" in tables  # the paper's figure beside ours
    for name in ("fig1_paper.png", "fig2_paper.png"):
        assert (out / name).stat().st_size > 20_000


def test_prr_is_never_riskier_than_its_fallback(paper_run):
    _, out = paper_run
    paper = json.loads((out / "results.json").read_text())["paper"]
    for cause in CAUSES:
        for outcome in OUTCOMES:
            offline = paper["offline"][cause][outcome]
            assert offline["prr_risk"] <= offline["lqr_risk"] * (1 + 1e-9)
            online = paper["online"][cause][outcome]
            assert online["mean_online_risk_to_go"] <= online["mean_offline_risk_to_go"] * (
                1 + 1e-9
            )
            assert online["mean_offline_risk_to_go"] <= online["mean_lqr_risk_to_go"] * (1 + 1e-9)


def test_trial_draws_are_reproducible_and_inside_x0(data_dir):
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

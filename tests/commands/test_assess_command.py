"""``prreach-gcs assess`` end to end on the sample missions and the embedded map."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from prreach_gcs.cli import main
from prreach_gcs.commands.assess import EXIT_REJECT
from prreach_gcs.maps.registry import DATA_ENV
from prreach_gcs.store import Verdict, create_store

ROOT = Path(__file__).resolve().parents[2]
SAFE = ROOT / "missions" / "independence-mall-hop.waypoints"
FAST = ["--period-steps", "20", "--horizon", "10"]


def test_safe_mission_is_accepted_with_exit_code_zero(tmp_path, capsys):
    out = tmp_path / "a.json"
    code = main(["assess", str(SAFE), "--no-gains", "--json", str(out), *FAST])
    assert code == 0
    document = json.loads(out.read_text())
    assert document["verdict"] == "accept" and document["risk"] == 0.0
    assert "ACCEPT" in capsys.readouterr().out


def test_threshold_decides_the_exit_code(tmp_path):
    plan = tmp_path / "hop.plan"
    # The same hop, moved 300 m west over the rowhouses of Old City.
    text = SAFE.read_text().replace("-75.1495", "-75.1530")
    plan.write_text(text)
    assert main(["assess", str(plan), "--no-gains", "--threshold", "1e-12", *FAST]) == 1
    assert main(["assess", str(plan), "--no-gains", "--threshold", "0.5", *FAST]) == 0


def test_results_are_stored_with_gain_sets(tmp_path):
    url = f"sqlite:///{tmp_path / 'gcs.db'}"
    assert main(["assess", str(SAFE), "--db", url, *FAST]) == 0
    store = create_store(url)
    (mission,) = store.missions()
    assert mission.format == "wpl" and mission.content == SAFE.read_text()
    (assessment,) = store.assessments(mission_id=mission.id)
    assert assessment.verdict is Verdict.ACCEPT
    assert assessment.result["assumptions"]["risk_period_steps_N"] == 20
    assert {(r.cause, r.outcome) for r in assessment.risks if r.leg is None} == {
        (c, o) for c in ("rotor", "sensor", "wind") for o in ("person", "building")
    }
    gain_sets = store.gain_sets(assessment_id=assessment.id)
    assert len(gain_sets) == 6 and all(len(g.matrix) == 4 for g in gain_sets)
    store.dispose()


def test_plot_is_written(tmp_path):
    png = tmp_path / "a.png"
    assert main(["assess", str(SAFE), "--no-gains", "--plot", str(png), *FAST]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tx\t-75.1\t12\t1\n", r"item 0, field 'LAT'"),
        ('{"fileType": "Plan"}', r"field 'mission': missing"),
    ],
)
def test_malformed_mission_is_an_error_with_exit_code_two(tmp_path, capsys, content, pattern):
    path = tmp_path / "bad.plan"
    path.write_text(content)
    assert main(["assess", str(path), "--no-gains"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("prreach-gcs assess: error: ") and "bad.plan" in err
    assert re.search(pattern, err)


def test_map_without_a_frame_is_refused(capsys, monkeypatch):
    monkeypatch.delenv(DATA_ENV, raising=False)  # the embedded paper grids, in map units
    assert main(["assess", str(SAFE), "--map", "paper", "--no-gains"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("prreach-gcs assess: error: ") and "geographic frame" in err


def test_mission_off_the_map_is_rejected_and_says_why(tmp_path, capsys):
    nyc = tmp_path / "nyc.waypoints"  # the same hop in Manhattan, far off the Philadelphia map
    nyc.write_text(SAFE.read_text().replace("39.95", "40.75").replace("-75.149", "-73.985"))
    out = tmp_path / "nyc.json"
    assert main(["assess", str(nyc), "--no-gains", "--json", str(out), *FAST]) == 1
    assert json.loads(out.read_text())["reason"] == "outside the hazard map"
    assert "REJECT (outside the hazard map)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        (["--wind", "1e6", "0"], "wind speed 1e+06 m/s is outside the limits 0..25 m/s"),
        (["--position-uncertainty", "5000"], "position uncertainty 5000 m is outside"),
    ],
)
def test_assumptions_beyond_limits_are_one_line_errors(capsys, extra, pattern):
    assert main(["assess", str(SAFE), "--no-gains", *FAST, *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and pattern in captured.err


def test_suggest_writes_a_lower_risk_plan_and_prints_before_and_after(tmp_path, capsys):
    out = tmp_path / "suggested.plan"
    short_hop = ROOT / "missions" / "center_city_east_short_hop.plan"
    code = main(["assess", str(short_hop), "--no-gains", "--suggest", str(out), *FAST])
    assert code == 0
    printed = capsys.readouterr().out
    assert "where the risk comes from" in printed
    match = re.search(r"suggested route: risk (\S+) -> (\S+) \(nominal gains\)", printed)
    assert match, printed
    before, after = (float(v) for v in match.groups())
    assert after < before
    suggested = main(["assess", str(out), "--no-gains", "--json", str(tmp_path / "s.json"), *FAST])
    assert suggested == 0
    assert json.loads((tmp_path / "s.json").read_text())["risk"] == pytest.approx(
        after, rel=1e-3
    )  # printed to 4 digits


def test_a_plans_geofence_is_checked_and_reported(fenced_short_hop, tmp_path, capsys):
    path = fenced_short_hop
    out = tmp_path / "fenced.json"
    assert main(["assess", str(path), "--no-gains", "--json", str(out), *FAST]) == EXIT_REJECT
    printed = capsys.readouterr().out
    (verdict,) = [text for text in printed.splitlines() if text.startswith("success probability")]
    assert ": REJECT (reach set leaves the geofence: " in verdict
    assert "inside exclusion zone 0" in verdict
    (line,) = [text for text in printed.splitlines() if text.startswith("fence:")]
    # the whole 3 m circle is under the 5 m box: its centre is 3 m inside
    assert "the farthest 3.0 m, inside exclusion zone 0, leg 0 window 0" in line
    document = json.loads(out.read_text())
    assert document["verdict"] == "reject"
    assert document["reason"].startswith("reach set leaves the geofence: ")
    breaches = document["fence_breaches"]
    assert breaches and {b["zone"] for b in breaches} == {"inside exclusion zone 0"}
    # near home: the first 8 s from the 5 m box, to 10 s from the GPS glitch's 15 m (city)
    assert all(b["leg"] in (0, 1) and b["start_time_s"] <= 10 for b in breaches)
    assert max(b["start_time_s"] for b in breaches if b["cause"] != "sensor") < 10


def test_the_city_hazard_model_is_chosen_and_recorded(tmp_path, capsys):
    out = tmp_path / "city.json"
    assert main(["assess", str(SAFE), "--no-gains", "--json", str(out), *FAST,
                 "--hazard-model", "city"]) == 0  # fmt: skip
    assumptions = json.loads(out.read_text())["assumptions"]
    assert assumptions["hazard_model"] == "city"
    sensor = assumptions["cause_models"]["sensor"]
    assert sensor["onset_half_width_m"] == 15.0 and 0 < sensor["horizon_s"] <= 2.0
    # Windows of 1 s would restart the GPS glitch mid-recovery: a one-line error.
    short = ["--period-steps", "10", "--horizon", "10", "--hazard-model", "city"]
    assert main(["assess", str(SAFE), "--no-gains", *short]) == 2
    captured = capsys.readouterr()
    assert "sensor cause lasts" in captured.err and captured.err.count("\n") == 1

"""Assessments: an operator submits a mission file and watches it complete; the report."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import expect

from prreach_gcs.mission import parse_plan
from sim.harness import poll_until
from tests.web.conftest import ROOT

MISSIONS = ROOT / "missions"


@pytest.mark.parametrize(
    "mission", ["center_city_east_short_hop.plan", "center_city_east_short_hop.waypoints"]
)
def test_an_operator_submits_a_mission_and_reads_its_report(dashboard, open_tab, mission):
    tab = open_tab(dashboard.url)
    page = tab.login(dashboard.tokens["operator"], "#/assessments")
    form = page.get_by_test_id("control-submit-assessment")
    form.locator('input[name="mission"]').set_input_files(MISSIONS / mission)
    form.locator('button[type="submit"]').click()
    expect(page.get_by_test_id("submit-message")).to_contain_text(f"{mission}: assessment #")
    (record,) = dashboard.store.assessments()
    row = page.get_by_test_id(f"assessment-{record.id}")
    expect(row).to_be_visible()
    expect(row).to_have_attribute("data-status", "done", timeout=120_000)
    expect(row).to_contain_text("accept")
    tab.screenshot("assessments", docs=True)

    row.get_by_role("link", name=f"#{record.id}").click()
    report = page.get_by_test_id("assessment-report")
    expect(report.get_by_test_id("verdict")).to_have_text("accept")
    expect(report).to_contain_text("against a threshold of 0.00100")
    table = report.get_by_test_id("risk-table")
    # legs x (cause x outcome): three causes of two outcomes each, a row per leg and the total
    expect(table.locator("thead tr").first.locator("th.group")).to_have_text(
        ["rotor", "sensor", "wind"]
    )
    expect(table.locator("thead tr").nth(1).locator("th")).to_have_text(["building", "person"] * 3)
    stored = dashboard.store.assessments()[0]
    legs = len(stored.result["legs"])
    expect(table.locator("tbody tr")).to_have_count(legs + 1)
    map_ = report.get_by_test_id("map")
    expect(map_).to_have_attribute("data-mission", "1")
    expect(map_.locator("path.footprint").first).to_be_visible()
    tab.screenshot("assessment", docs=True)

    with page.expect_download() as download:
        report.get_by_test_id("download-json").click()
    document = json.loads(download.value.path().read_text())
    assert document["id"] == record.id and document["verdict"] == "accept"
    with page.expect_download() as download:
        report.get_by_test_id("download-geojson").click()
    assert json.loads(download.value.path().read_text())["type"] == "FeatureCollection"
    with page.expect_download() as download:
        report.get_by_test_id("download-plot").click()
    assert download.value.path().read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def submitted_report(dashboard, open_tab, mission: Path):
    """Submit ``mission`` from the assessments page as an operator; its report once done."""
    page = open_tab(dashboard.url).login(dashboard.tokens["operator"], "#/assessments")
    form = page.get_by_test_id("control-submit-assessment")
    form.locator('input[name="mission"]').set_input_files(mission)
    form.locator('button[type="submit"]').click()
    expect(page.get_by_test_id("submit-message")).to_contain_text(f"{mission.name}: assessment #")
    (record,) = dashboard.store.assessments()
    row = page.get_by_test_id(f"assessment-{record.id}")
    expect(row).to_have_attribute("data-status", "done", timeout=120_000)
    row.get_by_role("link", name=f"#{record.id}").click()
    return page.get_by_test_id("assessment-report")


def test_the_form_submits_the_chosen_hazard_model(dashboard, open_tab):
    page = open_tab(dashboard.url).login(dashboard.tokens["operator"], "#/assessments")
    form = page.get_by_test_id("control-submit-assessment")
    form.locator('input[name="mission"]').set_input_files(
        MISSIONS / "center_city_east_short_hop.plan"
    )
    form.locator('select[name="hazard_model"]').select_option("uniform")
    form.locator('button[type="submit"]').click()
    expect(page.get_by_test_id("submit-message")).to_contain_text("assessment #")
    (record,) = dashboard.store.assessments()
    assert record.options["hazard_model"] == "uniform"


def test_the_report_says_why_a_mission_off_the_map_is_rejected(dashboard, open_tab, tmp_path):
    hop = (MISSIONS / "independence-mall-hop.waypoints").read_text()
    nyc = tmp_path / "nyc.waypoints"  # the same hop in Manhattan, far off the Philadelphia map
    nyc.write_text(hop.replace("39.95", "40.75").replace("-75.149", "-73.985"))
    report = submitted_report(dashboard, open_tab, nyc)
    expect(report.get_by_test_id("verdict")).to_have_text("reject")
    expect(report.get_by_test_id("verdict-reason")).to_have_text("outside the hazard map")


def test_the_report_says_why_a_mission_whose_reach_set_leaves_its_geofence_is_rejected(
    dashboard, open_tab, fenced_short_hop
):
    report = submitted_report(dashboard, open_tab, fenced_short_hop)
    expect(report.get_by_test_id("verdict")).to_have_text("reject")
    reason = report.get_by_test_id("verdict-reason")
    expect(reason).to_contain_text("reach set leaves the geofence: ")
    expect(reason).to_contain_text("inside exclusion zone 0, leg 0 window 0")


def test_a_bad_file_is_refused_with_its_reason(dashboard, open_tab, tmp_path):
    bad = tmp_path / "broken.plan"
    bad.write_text('{"fileType": "Plan", "mission": {"items": "nope"}}')
    tab = open_tab(dashboard.url)
    tab.expected_refusals.add("status of 422 (Unprocessable Entity) /api/v1/assessments")
    page = tab.login(dashboard.tokens["operator"], "#/assessments")
    form = page.get_by_test_id("control-submit-assessment")
    form.locator('input[name="mission"]').set_input_files(bad)
    form.locator('button[type="submit"]').click()
    message = page.get_by_test_id("submit-message")
    expect(message).to_contain_text("broken.plan: ")
    expect(message).to_contain_text("field 'mission.version': missing")
    assert dashboard.store.assessments() == []


def shown(risk: float) -> str:
    """A risk below 1e-3 as the dashboard prints it (JavaScript's toExponential(2))."""
    mantissa, exponent = f"{risk:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def test_an_operator_asks_for_a_lower_risk_route_and_a_regulator_reads_it(dashboard, open_tab):
    mission = MISSIONS / "center_city_east_short_hop.plan"
    headers = {"Authorization": f"Bearer {dashboard.tokens['operator']}",
               "content-type": "application/json"}  # fmt: skip
    submitted = httpx.post(f"{dashboard.url}/api/v1/assessments", content=mission.read_bytes(),
                           headers=headers, timeout=30)  # fmt: skip
    original = submitted.json()["id"]
    poll_until(lambda: dashboard.store.assessment(original).status == "done", 240.0, "assessed")
    tab = open_tab(dashboard.url)
    page = tab.login(dashboard.tokens["operator"], f"#/assessments/{original}")
    card = page.get_by_test_id("suggestion")
    form = card.get_by_test_id("control-suggest")
    form.locator('input[name="corridor"]').fill("150")
    form.locator('button[type="submit"]').click()
    expect(card.get_by_test_id("suggestion-status")).to_contain_text(
        "Searching routes within 150 m"
    )
    result = card.get_by_test_id("suggestion-result")
    expect(result).to_be_visible(timeout=400_000)
    expect(card.get_by_test_id("suggestion-status")).to_have_attribute("data-status", "done")
    job = httpx.get(f"{dashboard.url}/api/v1/assessments/{original}/suggestion",
                    headers=headers, timeout=30).json()["result"]  # fmt: skip
    risk = result.get_by_test_id("suggestion-risk")
    expect(risk).to_contain_text(f"{shown(job['risk_before'])} → {shown(job['risk_after'])}")
    expect(result.get_by_test_id("suggestion-verdict")).to_contain_text(job["verdict"])
    expect(result.get_by_test_id("suggestion-detour")).to_contain_text(
        f"+{job['extra_distance_m']:.0f} m"
    )
    tab.screenshot("suggestion", docs=True)
    with page.expect_download() as download:
        result.get_by_test_id("download-suggested-plan").click()
    plan = parse_plan(download.value.path().read_text(), source="suggested.plan")
    assert plan.digest() == parse_plan(json.dumps(job["plan"]), source="job").digest()
    result.get_by_test_id("suggestion-report").click()
    report = page.get_by_test_id("assessment-report")
    expect(report).to_contain_text(f"Assessment #{job['assessment_id']}")
    expect(report.get_by_test_id("verdict")).to_have_text(job["verdict"])

    reader = open_tab(dashboard.url)
    page = reader.login(dashboard.tokens["regulator"], f"#/assessments/{original}")
    card = page.get_by_test_id("suggestion")
    expect(card.get_by_test_id("suggestion-result")).to_be_visible()
    expect(card.get_by_test_id("suggestion-risk")).to_contain_text(shown(job["risk_after"]))
    expect(card.locator("form, button, input")).to_have_count(0)

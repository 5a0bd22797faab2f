"""Persisting an assessment: the mission, its breakdown and its gain sets in a real SQLite store."""

from __future__ import annotations

import numpy as np
import pytest

from prreach_gcs.domain import Cause, Verdict
from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.mission import Command, Home, Mission, MissionItem, format_plan
from prreach_gcs.service.assessment import AssessmentConfig, assess_mission
from prreach_gcs.service.records import save_assessment
from prreach_gcs.store import GainOrigin, GainStatus, create_store

FRAME = LocalFrame(39.9469, -75.1524, 0.0)


def waypoint(north_m: float, east_m: float, command: Command = Command.NAV_WAYPOINT):
    lat, lon, _ = FRAME.to_wgs84(north_m, east_m)
    return MissionItem(
        command=command, latitude_deg=float(lat), longitude_deg=float(lon), altitude_m=30.0
    )


@pytest.fixture(scope="module")
def assessed():
    mission = Mission(
        Home(FRAME.lat_deg, FRAME.lon_deg, 0.0),
        (waypoint(0.0, 0.0, Command.NAV_TAKEOFF), waypoint(120.0, 0.0)),
        10.0,
    )
    values = np.zeros((20, 20))
    values[:, 11:] = 0.5  # a hazard patch east of the route
    maps = {"person": GridMap((-100.0, 300.0, -200.0, 200.0), values)}
    config = AssessmentConfig(period_steps=10, horizon=25, causes=(Cause.ROTOR,))
    return mission, assess_mission(mission, maps, FRAME, config=config, map_name="patch")


def test_save_assessment_keeps_the_mission_the_breakdown_and_the_gains(assessed):
    mission, assessment = assessed
    store = create_store("sqlite://")
    content = format_plan(mission)
    saved = save_assessment(store, assessment, content, name="hop")

    (record,) = store.missions()
    assert record.id == saved.mission.id and record.name == "hop"
    stored = store.assessment(saved.assessment.id)
    assert stored.mission_id == record.id
    assert stored.risk == pytest.approx(assessment.risk)
    assert stored.success_probability == pytest.approx(1.0 - assessment.risk)
    assert stored.verdict is assessment.verdict and stored.verdict in set(Verdict)
    assert stored.result == assessment.to_dict()

    rows = {(r.cause, r.outcome, r.leg): r.risk for r in stored.risks}
    expected = {(r.cause, r.outcome, r.leg): r.risk for r in assessment.risk_rows()}
    assert rows == pytest.approx(expected)
    assert ("rotor", "person", None) in rows  # the whole-mission row beside the legs'

    (gain_set,) = store.gain_sets(assessment_id=stored.id)
    offline = assessment.gain_sets[0]
    assert gain_set.origin is GainOrigin.OFFLINE and gain_set.status is GainStatus.COMPUTED
    assert (gain_set.cause, gain_set.outcome) == ("rotor", "person")
    np.testing.assert_allclose(np.array(gain_set.matrix), offline.K)
    assert gain_set.details["verified"] == offline.verified
    assert gain_set.details["window"] == offline.window
    store.dispose()


def test_an_assessment_whose_gain_sets_fail_to_store_is_not_stored_either(
    assessed, store, monkeypatch
):
    # As a crash between the assessment and its sets: a restart must not find the
    # assessment (its latest) without the verified sets it would fly.
    mission, assessment = assessed

    def killed(*args, **kwargs):
        raise RuntimeError("killed before the gain sets")

    monkeypatch.setattr(store, "add_gain_set", killed)
    with pytest.raises(RuntimeError, match="killed"):
        save_assessment(store, assessment, format_plan(mission), name="hop")
    assert store.assessments() == [] and store.missions() == []
    monkeypatch.undo()
    saved = save_assessment(store, assessment, format_plan(mission), name="hop")
    assert [a.id for a in store.assessments()] == [saved.assessment.id]
    assert len(store.gain_sets(assessment_id=saved.assessment.id)) == 1

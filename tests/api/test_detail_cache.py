"""A done assessment's detail is served from the API's cache of its immutable parts, and what
may still change (its gain sets, its artifacts) shows at once (on SQLite and PostgreSQL)."""

from __future__ import annotations

from sqlalchemy import update

from prreach_gcs.api.views import AssessmentDetails
from prreach_gcs.store import Assessment
from prreach_gcs.store.models import utc_now
from prreach_gcs.store.queries import Scope
from prreach_gcs.store.submissions import save_artifacts


def test_a_cached_detail_shows_gain_set_and_artifact_changes_at_once(api):
    seeds = api.seeds["acme"]
    path = f"/api/v1/assessments/{seeds.assessment}"
    cache: AssessmentDetails = api.app.state.assessment_details
    with api.client(api.token("operator", "acme")) as acme:
        first = acme.get(path)
        assert first.status_code == 200 and first.json()["artifacts_ready"] is False
        assert len(cache) >= 1 and acme.get(path).content == first.content
        api.store.set_gain_status(seeds.gain_set, "uploaded", gain_id=7, details={"ack": 0})
        save_artifacts(api.store, seeds.assessment, geometry={"type": "FeatureCollection",
                       "features": []}, plot_png=None)  # fmt: skip
        changed = acme.get(path)
        (gain_set,) = changed.json()["gain_sets"]
        assert (gain_set["status"], gain_set["gain_id"]) == ("uploaded", 7)
        assert gain_set["verification"] == {"verified": True, "ack": 0}
        assert changed.json()["artifacts_ready"] is True
        # What a cold cache reads from the store alone is byte for byte what was served.
        api.app.state.assessment_details = AssessmentDetails(api.store)
        assert acme.get(path).content == changed.content


def test_another_organisation_never_gets_a_cached_detail(api):
    path = f"/api/v1/assessments/{api.seeds['acme'].submission}"
    with api.client(api.token("operator", "acme")) as acme:
        assert acme.get(path).status_code == 200
    with api.client(api.token("operator", "globex")) as globex:
        assert globex.get(path).status_code == 404


def test_the_cache_keeps_the_details_read_last(api):
    details = AssessmentDetails(api.store, size=2)
    ids = [api.seeds["acme"].assessment, api.seeds["acme"].submission,
           api.seeds["globex"].assessment]  # fmt: skip
    before = [details.body(i, Scope()) for i in ids]
    assert len(details) == 2
    # A done assessment's result never changes; changed here behind the cache's back, it
    # shows only in the body of the one no longer kept: the oldest.
    with api.store.session() as session:
        session.execute(update(Assessment).where(Assessment.id.in_(ids))
                        .values(result={"note": "changed"}))  # fmt: skip
    assert details.body(ids[2], Scope()) == before[2]
    assert details.body(ids[1], Scope()) == before[1]
    assert b"changed" in details.body(ids[0], Scope())
    # Another assessment with the same id (a recreated database) is not served the body.
    with api.store.session() as session:
        session.execute(update(Assessment).where(Assessment.id == ids[2])
                        .values(created_at=utc_now()))  # fmt: skip
    assert b"changed" in details.body(ids[2], Scope())

"""A done assessment's detail is served from the API's cache of its immutable parts, and what
may still change (its gain sets, its artifacts) shows at once (on SQLite and PostgreSQL)."""

from __future__ import annotations

from dataclasses import replace
from datetime import timedelta

from prreach_gcs.api.views import DetailCache, assessment_detail_parts
from prreach_gcs.store.queries import AssessmentLive, Scope, assessment_record
from prreach_gcs.store.submissions import save_artifacts


def test_a_cached_detail_shows_gain_set_and_artifact_changes_at_once(api):
    seeds = api.seeds["acme"]
    path = f"/api/v1/assessments/{seeds.assessment}"
    cache: DetailCache = api.app.state.detail_cache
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
        api.app.state.detail_cache = DetailCache()
        assert acme.get(path).content == changed.content


def test_another_organisation_never_gets_a_cached_detail(api):
    path = f"/api/v1/assessments/{api.seeds['acme'].submission}"
    with api.client(api.token("operator", "acme")) as acme:
        assert acme.get(path).status_code == 200
    with api.client(api.token("operator", "globex")) as globex:
        assert globex.get(path).status_code == 404


def test_the_cache_keeps_the_details_read_last(api):
    cache = DetailCache(size=2)
    ids = [api.seeds["acme"].assessment, api.seeds["acme"].submission,
           api.seeds["globex"].assessment]  # fmt: skip
    records = [assessment_record(api.store, i, Scope()) for i in ids]
    for record in records:
        cache.put(record, assessment_detail_parts(record))
    live = [AssessmentLive.of(record) for record in records]
    assert cache.get(live[0], ids[0]) is None  # the oldest went
    assert cache.get(live[1], ids[1]) is not None and cache.get(live[2], ids[2]) is not None
    # Another assessment with the same id (a recreated database) is not served the parts.
    recreated = replace(live[1], created_at=live[1].created_at + timedelta(seconds=1))
    assert cache.get(recreated, ids[1]) is None

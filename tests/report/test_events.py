"""Event records as text: one line each, and the timeline of a hazard response."""

from __future__ import annotations

import pytest

from prreach_gcs.report.events import format_event, response_summary, timeline
from prreach_gcs.store import EventKind, create_store


@pytest.fixture
def events():
    store = create_store("sqlite://")
    record = store.record_event
    record(EventKind.CONNECTED, monotonic_s=10.0)
    record(EventKind.HAZARD_DETECTED, monotonic_s=12.0, details={"cause": "wind", "signal": "wind"})
    solve = {"solve_time_s": 0.2, "verified": True, "risk_before": 0.02, "risk_after": 0.01}
    record(EventKind.SOLVE_FINISHED, monotonic_s=12.25, details=solve)
    record(EventKind.RISK_TO_GO, monotonic_s=12.5, details={"before": 0.04, "after": 0.03})
    upload = {"origin": "online", "gain_id": 7, "message": "gain set 7 active", "upload_s": 0.05}
    record(EventKind.VERIFIED, monotonic_s=12.3, details=upload)
    yield store.events()
    store.dispose()


def test_one_line_per_event_with_short_values(events):
    line = format_event(events[2])
    assert "solve_finished: solve_time_s=0.2, verified=True, risk_before=0.02" in line
    assert line.split()[0].count(":") == 2  # HH:MM:SS.mmm


def test_the_timeline_measures_latency_from_detection(events):
    lines = timeline(events)
    assert lines[1].startswith("event timeline")
    assert lines[2].strip().startswith("t =   0.000 s")
    assert "hazard: wind (wind)" in lines
    text = "\n".join(lines)
    assert "solve finished  +   250 ms (solve 0.200 s, verified True)" in text
    assert "risk over the solved window 0.02 -> 0.01" in text
    assert "0.04 with the gains flown before -> 0.03 with the new ones (-25.00%)" in text
    assert '+   300 ms {"origin": "online", "gain_id": 7, "message": "gain set 7 active"}' in text


def test_no_hazard_no_response(events):
    assert response_summary(events[:1]) == ["no hazard detected"]
    assert timeline([]) == []

"""``/events``: the event log, and its live feed as Server-Sent Events.

The stream tails the events table (the store is the one source of truth, shared by every
replica), so a reconnecting client that sends ``Last-Event-ID`` misses nothing.  Each message
is ``id: <event id>``, ``event: <kind>``, ``data: <EventPublic JSON>``.  The caller's token is
checked again at every poll: a revoked token's stream ends at once.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

import anyio
from fastapi import APIRouter, Header, Query, Request
from sse_starlette import EventSourceResponse, ServerSentEvent

from prreach_gcs.api.deps import Caller, Reader, SettingsDep, StoreDep
from prreach_gcs.api.params import MAX_ID, IdFilter, WindowDep, listed
from prreach_gcs.api.schemas import EventPublic, Page
from prreach_gcs.api.views import event_view
from prreach_gcs.store import Event, EventKind, Store
from prreach_gcs.store.access import authenticate_id
from prreach_gcs.store.queries import latest_event_id, tail_events

router = APIRouter(prefix="/events", tags=["events"])
KindsFilter = Annotated[list[EventKind] | None, Query(description="only these kinds")]


@router.get("", summary="Events, newest first")
async def list_events(
    caller: Reader,
    store: StoreDep,
    window: WindowDep,
    vehicle_id: IdFilter = None,
    flight_id: IdFilter = None,
    kind: KindsFilter = None,
) -> Page[EventPublic]:
    return await listed(
        store, Event, caller, window, event_view, vehicle_id=vehicle_id, flight_id=flight_id,
        kinds=kind,
    )  # fmt: skip


@router.get(
    "/stream",
    summary="Live events (Server-Sent Events), resumable with Last-Event-ID",
    response_class=EventSourceResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "event stream"}},
)
async def stream_events(
    request: Request,
    caller: Reader,
    store: StoreDep,
    settings: SettingsDep,
    last_event_id: Annotated[
        int | None,
        Header(ge=0, le=MAX_ID, description="resume after this event id (sent by EventSource)"),
    ] = None,
) -> EventSourceResponse:
    start = last_event_id
    if start is None:
        start = await anyio.to_thread.run_sync(latest_event_id, store)
    return EventSourceResponse(
        _tail(request, store, caller, start, settings.stream_poll_s),
        ping=settings.stream_ping_s,
    )


async def _tail(
    request: Request, store: Store, caller: Caller, after_id: int, poll_s: float
) -> AsyncIterator[ServerSentEvent]:
    while not await request.is_disconnected():
        if not await anyio.to_thread.run_sync(authenticate_id, store, caller.token.id):
            return  # revoked or expired while streaming
        events = await anyio.to_thread.run_sync(_tail_once, store, caller, after_id)
        for event in events:
            after_id = event.id
            yield ServerSentEvent(
                data=event_view(event).model_dump_json(), id=str(event.id), event=event.kind.value
            )
        if not events:
            await anyio.sleep(poll_s)


def _tail_once(store: Store, caller: Caller, after_id: int) -> list[Event]:
    return tail_events(store, caller.scope, after_id=after_id)

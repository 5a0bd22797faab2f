"""Parameters shared by the routes: record ids, and the window of a list (page size, cursor,
time range)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Path, Query
from pydantic import AwareDatetime

from prreach_gcs.api.deps import Caller, SettingsDep, run_read
from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.schemas import Page
from prreach_gcs.store import Store, queries
from prreach_gcs.store.models import Base

__all__ = [
    "MAX_ID",
    "MAX_PAGE_LIMIT",
    "IdFilter",
    "RecordId",
    "WindowDep",
    "listed",
    "page_of",
]

MAX_PAGE_LIMIT = 500
MAX_ID = 2**31 - 1  # ids are INTEGER columns: 32 bits on PostgreSQL

RecordId = Annotated[int, Path(ge=1, le=MAX_ID)]
IdFilter = Annotated[int | None, Query(ge=1, le=MAX_ID)]
Item = TypeVar("Item")
Row = TypeVar("Row", bound=Base)


async def window(  # async: no worker thread for parsing parameters
    settings: SettingsDep,
    limit: Annotated[
        int | None, Query(ge=1, le=MAX_PAGE_LIMIT, description="page size (default 50)")
    ] = None,
    cursor: Annotated[
        str | None,
        Query(pattern=r"^[1-9][0-9]{0,9}$", description="`next_cursor` of the previous page"),
    ] = None,
    since: Annotated[AwareDatetime | None, Query(description="from this time (inclusive)")] = None,
    until: Annotated[AwareDatetime | None, Query(description="before this time")] = None,
) -> queries.Window:
    before_id = None if cursor is None else int(cursor)
    if before_id is not None and before_id > MAX_ID:
        raise ProblemError(
            422,
            "query.cursor: not a cursor this API gave",
            errors=[{"location": "query.cursor", "message": "not a cursor this API gave"}],
        )
    return queries.Window(limit or settings.page_limit, before_id, since, until)


WindowDep = Annotated[queries.Window, Depends(window)]


def page_of(page: queries.Page[Any], view: Callable[[Any], Item]) -> Page[Item]:
    items: Sequence[Item] = [view(row) for row in page.items]
    cursor = None if page.next_before_id is None else str(page.next_before_id)
    return Page[Any](items=list(items), next_cursor=cursor)


async def listed(
    store: Store,
    model: type[Row],
    caller: Caller,
    window: queries.Window,
    view: Callable[[Row], Item],
    **filters: Any,
) -> Page[Item]:
    """A list route's answer: the page of ``model`` rows ``caller`` may see in ``window``,
    narrowed by ``filters`` (those of :func:`~prreach_gcs.store.queries.list_page`), each row
    shown by ``view`` (read with :func:`~prreach_gcs.api.deps.run_read`)."""
    return await run_read(
        store,
        lambda: page_of(queries.list_page(store, model, caller.scope, window, **filters), view),
    )

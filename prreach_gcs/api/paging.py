"""Query parameters shared by the lists: page size, cursor and time range."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Query
from pydantic import AwareDatetime

from prreach_gcs.api.deps import SettingsDep
from prreach_gcs.api.schemas import Page
from prreach_gcs.store import queries

__all__ = ["MAX_PAGE_LIMIT", "PageParams", "PagingDep", "TimesDep", "page_of"]

MAX_PAGE_LIMIT = 500
Item = TypeVar("Item")


@dataclass(frozen=True)
class PageParams:
    limit: int
    before_id: int | None


def paging(
    settings: SettingsDep,
    limit: Annotated[
        int | None, Query(ge=1, le=MAX_PAGE_LIMIT, description="page size (default 50)")
    ] = None,
    cursor: Annotated[
        str | None,
        Query(pattern=r"^[1-9][0-9]{0,15}$", description="`next_cursor` of the previous page"),
    ] = None,
) -> PageParams:
    return PageParams(limit or settings.page_limit, None if cursor is None else int(cursor))


def time_range(
    since: Annotated[AwareDatetime | None, Query(description="from this time (inclusive)")] = None,
    until: Annotated[AwareDatetime | None, Query(description="before this time")] = None,
) -> queries.TimeRange:
    return queries.TimeRange(since, until)


PagingDep = Annotated[PageParams, Depends(paging)]
TimesDep = Annotated[queries.TimeRange, Depends(time_range)]


def page_of(page: queries.Page[Any], view: Callable[[Any], Item]) -> Page[Item]:
    items: Sequence[Item] = [view(row) for row in page.items]
    cursor = None if page.next_before_id is None else str(page.next_before_id)
    return Page[Any](items=list(items), next_cursor=cursor)

"""``/audit``: every write through the API (who, when, what); regulators and admins read it."""

from __future__ import annotations

from fastapi import APIRouter

from prreach_gcs.api.deps import AuditReader, StoreDep
from prreach_gcs.api.paging import PagingDep, TimesDep
from prreach_gcs.api.schemas import AuditEntryPublic, Page
from prreach_gcs.store.access import audit_entries

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("", summary="The audit log, newest first")
def list_audit(
    caller: AuditReader, store: StoreDep, paging: PagingDep, times: TimesDep
) -> Page[AuditEntryPublic]:
    entries = audit_entries(
        store,
        before_id=paging.before_id,
        limit=paging.limit + 1,
        since=times.since,
        until=times.until,
    )
    more = len(entries) > paging.limit
    entries = entries[: paging.limit]
    return Page[AuditEntryPublic](
        items=[AuditEntryPublic.model_validate(e) for e in entries],
        next_cursor=str(entries[-1].id) if more else None,
    )

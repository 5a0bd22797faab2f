"""``/audit``: every write through the API (who, when, what); regulators and admins read it."""

from __future__ import annotations

from fastapi import APIRouter

from prreach_gcs.api.deps import AuditReader, StoreDep
from prreach_gcs.api.params import WindowDep, page_of
from prreach_gcs.api.schemas import AuditEntryPublic, Page
from prreach_gcs.store import AuditEntry
from prreach_gcs.store.queries import list_page

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("", summary="The audit log, newest first")
def list_audit(
    caller: AuditReader,
    store: StoreDep,
    window: WindowDep,
    operator: str | None = None,
) -> Page[AuditEntryPublic]:
    page = list_page(
        store,
        AuditEntry,
        caller.scope,
        window,
        operator=operator,
    )
    return page_of(page, AuditEntryPublic.model_validate)

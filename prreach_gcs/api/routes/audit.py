"""``/audit``: every write through the API (who, when, what); regulators and admins read it."""

from __future__ import annotations

from fastapi import APIRouter

from prreach_gcs.api.deps import AuditReader, StoreDep
from prreach_gcs.api.params import WindowDep, listed
from prreach_gcs.api.schemas import AuditEntryPublic, Page
from prreach_gcs.store import AuditEntry

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("", summary="The audit log, newest first")
async def list_audit(
    caller: AuditReader,
    store: StoreDep,
    window: WindowDep,
    operator: str | None = None,
) -> Page[AuditEntryPublic]:
    return await listed(store, AuditEntry, caller, window, AuditEntryPublic.model_validate,
                  operator=operator)  # fmt: skip

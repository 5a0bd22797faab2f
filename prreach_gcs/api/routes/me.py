"""``/me``: who the caller's token belongs to (the dashboard's login and role)."""

from __future__ import annotations

from fastapi import APIRouter

from prreach_gcs.api.deps import Reader
from prreach_gcs.api.schemas import CallerPublic

router = APIRouter(prefix="/me", tags=["tokens"])


@router.get("", summary="The caller's token: name, role, organisation")
async def whoami(caller: Reader) -> CallerPublic:  # no I/O: on the loop
    token = caller.token
    return CallerPublic(
        name=token.name, role=token.role.value, operator=token.operator, expires_at=token.expires_at
    )

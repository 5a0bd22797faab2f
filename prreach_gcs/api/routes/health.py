"""``/healthz`` (the process answers) and ``/readyz`` (the database answers); no token."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy.exc import SQLAlchemyError

from prreach_gcs.api.deps import StoreDep
from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.schemas import Health
from prreach_gcs.store.queries import ping

router = APIRouter(tags=["health"])


@router.get("/healthz", summary="The process is up")
async def healthz() -> Health:
    return Health(status="ok")


@router.get("/readyz", summary="The database answers", responses={503: {"description": "not"}})
def readyz(store: StoreDep) -> Health:
    try:
        ping(store)
    except SQLAlchemyError as error:
        raise ProblemError(503, f"database unavailable: {type(error).__name__}") from error
    return Health(status="ok")

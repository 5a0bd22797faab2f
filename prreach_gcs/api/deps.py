"""Per-request dependencies: the store, the live fleet, the settings and the caller.

Everything comes from ``request.app.state`` (set by :func:`~prreach_gcs.api.app.create_app`),
so two apps in one process never share a database or a fleet.  The token's row is read on
every request, so a revocation or an expiry applies to the very next request.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, TypeVar

import anyio.to_thread
from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.settings import ApiSettings
from prreach_gcs.api.views import AssessmentDetails
from prreach_gcs.service.batches import Batches
from prreach_gcs.service.fleet import Fleet
from prreach_gcs.service.jobs import AssessmentQueue
from prreach_gcs.store import ApiToken, Role, Store
from prreach_gcs.store.access import Authenticator
from prreach_gcs.store.queries import Scope

__all__ = [
    "AdminCaller",
    "AuditReader",
    "Batches",
    "BatchesDep",
    "Caller",
    "DetailsDep",
    "FleetDep",
    "OperatorCaller",
    "QueueDep",
    "Reader",
    "SettingsDep",
    "StoreDep",
    "run_read",
]

T = TypeVar("T")


# The dependencies that only read app.state are ``async``: FastAPI runs a plain ``def`` one in
# a worker thread, and the hop cost more than the lookup.
async def get_store(request: Request) -> Store:
    return request.app.state.store


async def get_settings(request: Request) -> ApiSettings:
    return request.app.state.settings


async def get_assessment_details(request: Request) -> AssessmentDetails:
    return request.app.state.assessment_details


async def get_fleet(request: Request) -> Fleet | None:
    return request.app.state.fleet


async def get_queue(request: Request) -> AssessmentQueue:
    queue = request.app.state.queue
    if queue is None:
        raise ProblemError(503, "this service runs no assessment worker")
    return queue


async def get_batches(request: Request) -> Batches:
    batches = request.app.state.batches
    if batches is None:
        raise ProblemError(503, "this service runs no assessment batches")
    return batches


StoreDep = Annotated[Store, Depends(get_store)]
SettingsDep = Annotated[ApiSettings, Depends(get_settings)]
DetailsDep = Annotated[AssessmentDetails, Depends(get_assessment_details)]
FleetDep = Annotated[Fleet | None, Depends(get_fleet)]
QueueDep = Annotated[AssessmentQueue, Depends(get_queue)]
BatchesDep = Annotated[Batches, Depends(get_batches)]

bearer = HTTPBearer(
    auto_error=False,
    description="A token from `prreach-gcs token create`, sent as `Authorization: Bearer TOKEN`.",
)


@dataclass(frozen=True)
class Caller:
    """Who is calling: their token's record (never its value)."""

    token: ApiToken

    @property
    def role(self) -> Role:
        return self.token.role

    @property
    def scope(self) -> Scope:
        """An operator sees its own organisation; regulators and admins see everything."""
        return Scope(self.token.operator if self.role is Role.OPERATOR else None)


def unauthorised(detail: str, error: str | None = None) -> ProblemError:
    challenge = "Bearer" if error is None else f'Bearer error="{error}"'
    return ProblemError(401, detail, headers={"WWW-Authenticate": challenge})


async def run_read(store: Store, read: Callable[[], T]) -> T:
    """``read()``, a short read of ``store``: on the event loop for SQLite, in a worker thread
    for a database across a network.  A local read costs less than the hop to a thread and
    back (which also hands the GIL over twice), and work on the loop is what the API holds
    while a hazard response runs (``GiveWay``); a round trip to a server would stall every
    request behind it."""
    if store.engine.dialect.name == "sqlite":
        return read()
    return await anyio.to_thread.run_sync(read)


async def current_caller(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> Caller:
    if credentials is None:
        raise unauthorised("this needs a bearer token (Authorization: Bearer TOKEN)")
    check: Authenticator = request.app.state.authenticator
    token = await run_read(check.store, lambda: check(credentials.credentials))
    if token is None:
        raise unauthorised("the token is unknown, expired or revoked", "invalid_token")
    caller = Caller(token)
    request.state.caller = caller  # for the audit log
    return caller


Reader = Annotated[Caller, Depends(current_caller)]


def _require(*roles: Role) -> Callable[[Caller], Caller]:
    allowed = ", ".join(role.value for role in roles)

    async def check(caller: Reader) -> Caller:  # async: no worker thread for a comparison
        if caller.role not in roles:
            raise ProblemError(
                403, f"a {caller.role.value} token may not do this (needs {allowed})"
            )
        return caller

    return check


OperatorCaller = Annotated[Caller, Depends(_require(Role.OPERATOR))]
AdminCaller = Annotated[Caller, Depends(_require(Role.ADMIN))]
AuditReader = Annotated[Caller, Depends(_require(Role.REGULATOR, Role.ADMIN))]

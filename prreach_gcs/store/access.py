"""API access records: bearer tokens (stored only as a hash) and the audit log of writes.

A token is ``prg_`` + 43 URL-safe characters of :func:`secrets.token_urlsafe` (256 random
bits).  Only its SHA-256 is stored: with that much entropy a fast hash cannot be brute-forced,
and a lookup by hash needs no per-request key stretching.  The value is returned once, by
:func:`create_token`, and never logged.
"""

from __future__ import annotations

import hashlib
import secrets
from datetime import datetime, timedelta
from enum import StrEnum
from typing import Any

from sqlalchemy import ForeignKey, Integer, String, bindparam, select
from sqlalchemy.orm import Mapped, mapped_column

from prreach_gcs.store.models import Base, JSONType, UTCDateTime, Vehicle, enum_column, utc_now
from prreach_gcs.store.store import NotFoundError, Store

__all__ = [
    "ApiToken",
    "AuditEntry",
    "Authenticator",
    "Role",
    "TokenError",
    "assign_vehicle",
    "authenticate",
    "authenticate_id",
    "create_token",
    "hash_token",
    "record_audit",
    "revoke_token",
    "tokens",
]

TOKEN_PREFIX = "prg_"
TOKEN_BYTES = 32


class Role(StrEnum):
    OPERATOR = "operator"  # one organisation: submits and controls its own
    REGULATOR = "regulator"  # reads everything, writes nothing
    ADMIN = "admin"  # tokens and vehicle ownership


class TokenError(ValueError):
    """A token cannot be created or revoked as asked (the message says why)."""


class ApiToken(Base):
    """A bearer token's hash, role and lifetime; ``operator`` is the organisation of an operator."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    token_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[Role] = mapped_column(enum_column(Role))
    operator: Mapped[str | None] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now)
    expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime)

    def active(self, now: datetime) -> bool:
        return self.revoked_at is None and (self.expires_at is None or now < self.expires_at)


class AuditEntry(Base):
    """One write through the API: who (token name, role, organisation), when, what."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utc_now, index=True)
    token_id: Mapped[int | None] = mapped_column(ForeignKey("api_tokens.id"))
    token_name: Mapped[str | None] = mapped_column(String(200))
    role: Mapped[str | None] = mapped_column(String(32))
    operator: Mapped[str | None] = mapped_column(String(200))
    action: Mapped[str] = mapped_column(String(200))  # "POST /api/v1/assessments"
    status_code: Mapped[int] = mapped_column(Integer)
    details: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)


def hash_token(value: str) -> str:
    return hashlib.sha256(value.encode("utf-8")).hexdigest()


def create_token(
    store: Store,
    *,
    name: str,
    role: Role | str,
    operator: str | None = None,
    expires_days: float | None = None,
) -> tuple[ApiToken, str]:
    """A new token ``name``: its record and its value (shown once, never stored)."""
    role = Role(role)
    if role is Role.OPERATOR and not operator:
        raise TokenError("an operator token needs --operator ORG (its organisation)")
    if role is not Role.OPERATOR and operator:
        raise TokenError(f"a {role} token belongs to no organisation; drop --operator")
    if expires_days is not None and expires_days <= 0:
        raise TokenError(f"--expires-days must be positive, got {expires_days:g}")
    value = TOKEN_PREFIX + secrets.token_urlsafe(TOKEN_BYTES)
    now = utc_now()
    token = ApiToken(
        name=name,
        token_sha256=hash_token(value),
        role=role,
        operator=operator,
        created_at=now,
        expires_at=None if expires_days is None else now + timedelta(days=expires_days),
    )
    with store.session() as session:
        if session.scalars(select(ApiToken).where(ApiToken.name == name)).first() is not None:
            raise TokenError(f"a token named {name!r} exists; pick another name")
        session.add(token)
        session.flush()
    return token, value


# Built once: a statement's cache key is computed per statement object, bound values aside.
_BY_HASH = select(ApiToken.__table__).where(ApiToken.token_sha256 == bindparam("sha256"))


def authenticate(store: Store, value: str, *, now: datetime | None = None) -> ApiToken | None:
    """The active token whose value is ``value``, else ``None`` (unknown, expired, revoked).

    Every call asks the database (a revocation by any process applies to the next call), in
    one Core statement: no session, no identity map."""
    with store.reading() as connection:
        row = connection.execute(_BY_HASH, {"sha256": hash_token(value)}).one_or_none()
    token = None if row is None else ApiToken(**row._mapping)  # detached, as store reads are
    return token if token is not None and token.active(now or utc_now()) else None


class Authenticator:
    """:func:`authenticate` for a request at a time: each call still reads the token's row,
    as the driver returns it (:class:`~prreach_gcs.store.raw.RawReads`), and a row unchanged
    since a call before reuses the record built from it then (a revocation changes the row;
    an expiry is checked against the clock on every call)."""

    def __init__(self, store: Store, size: int = 1024) -> None:
        self.store, self.size = store, size
        self._records: dict[tuple[Any, ...], ApiToken] = {}

    def __call__(self, value: str, *, now: datetime | None = None) -> ApiToken | None:
        rows = self.store.raw.rows(_BY_HASH, sha256=hash_token(value))
        if not rows:
            return None
        token = self._records.get(rows[0])
        if token is None:
            token = authenticate(self.store, value, now=now)
            if token is None:
                return None
            if len(self._records) >= self.size:
                self._records.clear()  # tokens in use are few; the next calls refill it
            self._records[rows[0]] = token
        return token if token.active(now or utc_now()) else None


def tokens(store: Store) -> list[ApiToken]:
    with store.session() as session:
        return list(session.scalars(select(ApiToken).order_by(ApiToken.id)))


def revoke_token(store: Store, name: str) -> ApiToken:
    """Revoke token ``name`` at once (revoking twice keeps the first time)."""
    with store.session() as session:
        token = session.scalars(select(ApiToken).where(ApiToken.name == name)).one_or_none()
        if token is None:
            raise TokenError(f"no token named {name!r}")
        token.revoked_at = token.revoked_at or utc_now()
        session.flush()
        return token


def record_audit(
    store: Store,
    *,
    token: ApiToken | None,
    action: str,
    status_code: int,
    details: dict[str, Any] | None = None,
) -> AuditEntry:
    entry = AuditEntry(
        token_id=None if token is None else token.id,
        token_name=None if token is None else token.name,
        role=None if token is None else token.role.value,
        operator=None if token is None else token.operator,
        action=action,
        status_code=status_code,
        details=details or {},
    )
    with store.session() as session:
        session.add(entry)
        session.flush()
        return entry


def assign_vehicle(store: Store, vehicle_id: int, operator: str | None) -> Vehicle:
    """Make organisation ``operator`` own vehicle ``vehicle_id`` (``None``: no one)."""
    with store.session() as session:
        vehicle = session.get(Vehicle, vehicle_id)
        if vehicle is None:
            raise NotFoundError(f"no vehicle {vehicle_id}")
        vehicle.operator = operator
        session.flush()
        return vehicle


def authenticate_id(store: Store, token_id: int, *, now: datetime | None = None) -> bool:
    """Whether token ``token_id`` is still active (for long requests such as streams)."""
    with store.read() as session:
        token = session.get(ApiToken, token_id)
    return token is not None and token.active(now or utc_now())

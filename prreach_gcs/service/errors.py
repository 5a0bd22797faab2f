"""The service's errors, one per answer a caller (the CLI, a REST layer) gives.

Each also subclasses the builtin it refines, so ``except ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["BadInputError", "BusyError", "ConflictError", "NotFoundError", "ServiceError"]


class ServiceError(Exception):
    """Base class of every error the service raises on purpose."""


class BadInputError(ServiceError, ValueError):
    """A request, configuration or mission the service cannot work with (HTTP 400/422)."""


class NotFoundError(ServiceError, LookupError):
    """A vehicle, mission or record that does not exist (HTTP 404)."""


class ConflictError(ServiceError, RuntimeError):
    """A request the current state forbids, such as re-assessing mid-assessment (HTTP 409)."""


class BusyError(ServiceError, RuntimeError):
    """No room for the work now (a full worker queue, a stopping service): nothing was
    started or stored; the caller may try again later (HTTP 503 with ``Retry-After``)."""

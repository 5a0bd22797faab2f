"""Gain-set upload: stage ``PRR_K{row}_{col}``, read back, commit ``PRR_GAIN_ID``, verify.

Staging and read-back are pipelined (:meth:`ParamClient.set_many`, ``read_back``): a few
round trips instead of 96, each echo matched by name and value, only missing ones re-sent.

The vehicle side (``sim/`` and the contract in DESIGN section 6) applies a staged set only
when all 48 values were written since the last commit attempt, are finite and give a
Schur-stable closed loop; otherwise the commit is refused and the old id stays active.  The
uploader never commits after a failed stage or read-back, so a vehicle never flies a
half-written matrix; its result says which of the three outcomes happened.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from prreach_gcs.domain import GAIN_SHAPE, GainStatus
from prreach_gcs.link.errors import LinkError
from prreach_gcs.link.params import ParamClient, ParamType, float32

__all__ = [
    "GAIN_ID_PARAM",
    "GAIN_SHAPE",
    "GainStatus",
    "GainUploadResult",
    "gain_param_name",
    "upload_gain_set",
]

GAIN_ID_PARAM = "PRR_GAIN_ID"


def gain_param_name(row: int, col: int) -> str:
    """``PRR_K{row}_{col}``, the parameter holding ``K[row, col]``."""
    return f"PRR_K{row}_{col}"


@dataclass(frozen=True)
class GainUploadResult:
    """Outcome of :func:`upload_gain_set`.

    ``active_id`` is the id the vehicle last reported as active (``None`` if unknown).
    """

    status: GainStatus
    gain_id: int
    active_id: int | None
    message: str
    elapsed_s: float


def upload_gain_set(
    params: ParamClient,
    K: np.ndarray,
    gain_id: int,
    *,
    clock: Callable[[], float] = time.monotonic,
) -> GainUploadResult:
    """Stage all 48 gains, read every one back, commit ``gain_id`` and verify it is active.

    Parameters
    ----------
    params
        Parameter client of the vehicle.
    K
        Gain matrix, shape ``(4, 12)``; the vehicle flies ``u = -K (x - x_ref)``.
    gain_id
        New id, different from the vehicle's active id (so an echo tells commit from refusal).
    clock
        Monotonic clock for ``elapsed_s``.

    Raises
    ------
    ValueError
        If ``K`` has the wrong shape or ``gain_id`` is already active.
    """
    K = np.asarray(K, dtype=float)
    if K.shape != GAIN_SHAPE:
        raise ValueError(f"Incompatible dimensions of K; expected {GAIN_SHAPE} but found {K.shape}")
    start = clock()

    def result(status: GainStatus, active: int | None, message: str) -> GainUploadResult:
        return GainUploadResult(status, gain_id, active, message, clock() - start)

    try:
        old_id = int(params.get(GAIN_ID_PARAM).value)
    except LinkError as error:
        return result(GainStatus.FAILED, None, f"cannot read {GAIN_ID_PARAM}: {error}")
    if old_id == gain_id:
        raise ValueError(f"gain id {gain_id} is already active; use a new id")
    try:
        _stage_and_read_back(params, K)
    except LinkError as error:
        return result(GainStatus.FAILED, old_id, f"not committed, id {old_id} active: {error}")
    try:
        echoed = int(params.set(GAIN_ID_PARAM, gain_id, ParamType.INT32).value)
        if echoed != gain_id:
            return result(GainStatus.REFUSED, echoed, f"vehicle kept id {echoed}")
        active = int(params.get(GAIN_ID_PARAM).value)
    except LinkError as error:
        return result(GainStatus.FAILED, None, f"commit of id {gain_id} unconfirmed: {error}")
    if active != gain_id:
        return result(GainStatus.FAILED, active, f"echo said {gain_id}, read-back says {active}")
    return result(GainStatus.VERIFIED, active, f"gain set {gain_id} active")


def _stage_and_read_back(params: ParamClient, K: np.ndarray) -> None:
    """Write all 48 gains, then read each back, both pipelined (``PIPELINE_WINDOW`` in
    flight); returns only when every echo and every read-back carries the value sent."""
    staged = {gain_param_name(row, col): float32(value) for (row, col), value in np.ndenumerate(K)}
    params.set_many({name: (value, ParamType.REAL32) for name, value in staged.items()})
    params.read_back(staged)

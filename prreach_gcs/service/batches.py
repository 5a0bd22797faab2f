"""What a batch of missions asks for (:class:`BatchRequest`) and what runs batches
(:class:`Batches`): the API submits through it and replica recovery takes batches over
through it, neither knowing that ``prreach_gcs.batch`` runs them on Dask."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from prreach_gcs.service.assessment_config import AssessmentConfig
from prreach_gcs.store import AssessmentBatch, AssessmentStatus

__all__ = ["UNFINISHED", "BatchRequest", "Batches"]

UNFINISHED = (AssessmentStatus.QUEUED, AssessmentStatus.RUNNING)


@dataclass(frozen=True)
class BatchRequest:
    """Missions as ``(file name, text)`` (``None``: unreadable) to assess on map ``map_name``
    with ``config``, stored on behalf of ``operator`` (an organisation, or nobody)."""

    missions: Sequence[tuple[str, str | None]]
    map_name: str
    config: AssessmentConfig
    cruise_speed_m_s: float
    operator: str | None = None

    def stored_config(self) -> dict[str, Any]:
        """What the batch assumed, as stored with it (read back by :meth:`from_stored`)."""
        return {
            "map": self.map_name,
            "threshold": self.config.threshold,
            "period_steps_N": self.config.period_steps,
            "horizon_T": self.config.horizon,
            "solve_gains": self.config.solve_gains,
            "cruise_speed_m_s": self.cruise_speed_m_s,
            "position_uncertainty_m": self.config.position_uncertainty_m,
            "loss_of_control_per_h": self.config.loss_of_control_per_h,
            "wind_m_s": list(self.config.wind_m_s),
            "hazard_model": self.config.hazard_model,
        }

    @classmethod
    def from_stored(cls, batch: AssessmentBatch) -> BatchRequest:
        """The request of ``batch``'s unfinished items (to run them again), as it was
        stored; an assumption a batch stored before it was kept is the default."""
        stored, default = batch.config, AssessmentConfig()
        north_m_s, east_m_s = stored.get("wind_m_s", default.wind_m_s)
        config = AssessmentConfig(
            threshold=stored["threshold"],
            period_steps=stored["period_steps_N"],
            horizon=stored["horizon_T"],
            solve_gains=stored["solve_gains"],
            position_uncertainty_m=stored.get(
                "position_uncertainty_m", default.position_uncertainty_m
            ),
            loss_of_control_per_h=stored.get(
                "loss_of_control_per_h", default.loss_of_control_per_h
            ),
            wind_m_s=(north_m_s, east_m_s),
            hazard_model=stored.get("hazard_model", default.hazard_model),
        )
        unfinished = [item for item in batch.items if item.status in UNFINISHED]
        return cls(
            missions=[(item.file, item.content) for item in unfinished],
            map_name=stored["map"],
            config=config,
            cruise_speed_m_s=stored["cruise_speed_m_s"],
            operator=batch.operator,
        )


class Batches(Protocol):
    """Runs batches of missions (``prreach_gcs.batch.runner.BatchRunner``, on Dask) for
    replica ``worker``."""

    worker: str | None

    def submit(self, request: BatchRequest) -> AssessmentBatch:
        """Record a batch, every mission queued, and start it."""

    def resume(self, batch_id: int) -> None:
        """Run the unfinished items of batch ``batch_id`` (taken over from a dead replica)."""

    def close(self) -> None:
        """Stop (when the service stops)."""

"""Batches submitted through the API, run in the background on Dask, one at a time.

:class:`BatchRunner` records the batch at once (so the API can answer 202 with its id) and
runs it on a worker thread of its own, which holds the Dask client: a scheduler's
(``--dask-scheduler`` of ``serve``) or, made on the first batch, a local cluster.  The batch's
rows (status, one item per mission) are its progress, read back by the status resource.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from dask.distributed import Client

from prreach_gcs.batch.run import MissionSource, batch_config, local_client, run_batch
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.store import AssessmentBatch, BatchStatus, Store

__all__ = ["BatchRunner"]

log = logging.getLogger(__name__)


class BatchRunner:
    """Runs submitted batches; :meth:`close` stops after the current mission's result."""

    def __init__(self, store: Store, *, scheduler: str | None = None) -> None:
        self.store, self.scheduler = store, scheduler
        self._client: Client | None = None
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="batch")

    def submit(
        self,
        sources: Sequence[MissionSource],
        *,
        named: NamedMap,
        config: AssessmentConfig,
        cruise_speed_m_s: float,
        operator: str | None,
    ) -> AssessmentBatch:
        """Record a batch of ``sources`` for ``operator`` and queue it; returns its row."""
        batch = self.store.start_batch(
            len(sources), config=batch_config(named, config, cruise_speed_m_s), operator=operator
        )
        self._thread.submit(self._run, batch.id, list(sources), named, config, cruise_speed_m_s,
                            operator)  # fmt: skip
        return batch

    def close(self) -> None:
        self._thread.shutdown(wait=True, cancel_futures=True)
        if self._client is not None:
            cluster = self._client.cluster  # ours only when we made a local one
            self._client.close()
            if cluster is not None:
                cluster.close()

    def _run(
        self,
        batch_id: int,
        sources: list[MissionSource],
        named: NamedMap,
        config: AssessmentConfig,
        cruise_speed_m_s: float,
        operator: str | None,
    ) -> None:
        try:
            run_batch(sources, client=self._dask(), named=named, config=config,
                      store=self.store, cruise_speed_m_s=cruise_speed_m_s, batch_id=batch_id,
                      operator=operator)  # fmt: skip
        except Exception:  # the batch row says failed; the runner takes the next batch
            log.exception("batch %d stopped", batch_id)
            self.store.finish_batch(batch_id, BatchStatus.FAILED)

    def _dask(self) -> Client:
        if self._client is None:
            self._client = (
                local_client() if self.scheduler is None else Client(self.scheduler, timeout="10s")
            )
        return self._client

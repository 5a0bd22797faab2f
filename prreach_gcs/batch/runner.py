"""Batches submitted through the API, run in the background on Dask, one at a time.

:class:`BatchRunner` records the batch at once (so the API can answer 202 with its id and
every mission queued) and runs it on a thread of its own, which holds the Dask client: a
scheduler's (``serve --dask-scheduler``) or, made on the first batch, a local cluster.  The
batch's rows (its status, one item per mission) are its progress, read back by the API.
A batch names the replica running it; when that replica dies another takes it over
(:mod:`prreach_gcs.service.recovery`) and :meth:`BatchRunner.resume` runs what it left.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

from dask.distributed import Client

from prreach_gcs.batch.run import close_client, request_sources, run_batch, start_batch
from prreach_gcs.maps.registry import load_map
from prreach_gcs.service.batches import BatchRequest
from prreach_gcs.store import AssessmentBatch, BatchStatus, Store

__all__ = ["BatchRunner"]

log = logging.getLogger(__name__)

STOPPED = "the service stopped before this batch ran; submit it again"


class BatchRunner:
    """Runs submitted batches of replica ``worker`` on the client ``connect()`` makes (on the
    first batch); :meth:`close` waits for the batch under way."""

    def __init__(
        self, store: Store, connect: Callable[[], Client], worker: str | None = None
    ) -> None:
        self.store, self._connect, self.worker = store, connect, worker
        self._client: Client | None = None
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="batch")
        self._unfinished: set[int] = set()  # batch ids submitted and not yet run through

    def submit(self, request: BatchRequest) -> AssessmentBatch:
        """Record batch ``request``, every mission queued, and queue it; returns its row."""
        batch = start_batch(self.store, request, self.worker)
        self._queue(batch.id, request)
        return batch

    def resume(self, batch_id: int) -> None:
        """Queue the unfinished items of batch ``batch_id`` (taken over by this replica)."""
        log.info("batch %d: taken over", batch_id)
        self._queue(batch_id, BatchRequest.from_stored(self.store.batch(batch_id)))

    def close(self) -> None:
        """Finish the batch under way; those still waiting fail ("submit it again")."""
        self._thread.shutdown(wait=True, cancel_futures=True)
        for batch_id in sorted(self._unfinished):
            self.store.finish_batch(batch_id, BatchStatus.FAILED, error=STOPPED)
        if self._client is not None:
            close_client(self._client)

    def _queue(self, batch_id: int, request: BatchRequest) -> None:
        self._unfinished.add(batch_id)
        self._thread.submit(self._run, batch_id, request)

    def _run(self, batch_id: int, request: BatchRequest) -> None:
        sources = request_sources(request)
        try:
            named = load_map(request.map_name)
            if self._client is None:
                self._client = self._connect()
            run_batch(sources, client=self._client, named=named, config=request.config,
                      store=self.store, cruise_speed_m_s=request.cruise_speed_m_s,
                      batch_id=batch_id, operator=request.operator)  # fmt: skip
        except Exception as error:  # the batch's rows say failed; the runner takes the next
            log.exception("batch %d stopped", batch_id)
            stopped = f"the batch stopped: {error}"
            self.store.finish_batch(batch_id, BatchStatus.FAILED, error=stopped)
        finally:
            self._unfinished.discard(batch_id)

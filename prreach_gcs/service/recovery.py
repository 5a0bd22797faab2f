"""Submissions left by a dead replica are run again: at ``serve``'s start, and every few
seconds after (a replica that dies while another runs is noticed too).

Each replica holds a lease ``replica:<holder>`` (:class:`~prreach_gcs.service.lease.LeaseKeeper`)
while it lives, and every submission it queues names it (``assessments.worker``).  A queued or
running submission whose replica's lease has expired (or that names none: made before
submissions did) is claimed by compare-and-set (one replica wins) and queued here again.
Submissions of a live replica are never touched, so replicas on one PostgreSQL never run one
twice at once.

Batches submitted through the API are taken over the same way: a running batch names its
replica (``assessment_batches.worker``); once that replica's lease has expired the batch is
claimed by compare-and-set and its unfinished items (queued, or running on the dead replica's
Dask client) are run again here.  A running ``assess-batch`` holds such a lease too, so a
batch it leaves when killed is taken over the same way (or by ``assess-batch --resume``).
"""

from __future__ import annotations

import logging
import threading

from sqlalchemy.exc import SQLAlchemyError

from prreach_gcs.service.batches import Batches
from prreach_gcs.service.jobs import AssessmentQueue, stored_request
from prreach_gcs.service.lease import LeaseKeeper, lease_holders
from prreach_gcs.store import Store
from prreach_gcs.store.submissions import claim_submission, unfinished_submissions

__all__ = ["RECOVER_S", "SubmissionRecovery", "live_replicas", "replica_lease_key"]

log = logging.getLogger(__name__)

RECOVER_S = 5.0


def replica_lease_key(holder: str) -> str:
    return f"replica:{holder}"


def live_replicas(store: Store) -> set[str]:
    """The lease keys of the replicas (and ``assess-batch`` processes) alive now."""
    holders = lease_holders(store)
    return {key for key, (_, _, left_s) in holders.items() if left_s > 0}


class SubmissionRecovery:
    """Keeps this replica's lease on ``leases`` and takes over dead replicas' submissions
    into ``queue`` and their batches into ``batches`` (whose ``worker`` must both be
    ``leases.holder``)."""

    def __init__(
        self,
        queue: AssessmentQueue,
        leases: LeaseKeeper,
        *,
        batches: Batches | None = None,
        every_s: float = RECOVER_S,
    ):
        names = [queue.worker] + ([] if batches is None else [batches.worker])
        if any(name != leases.holder for name in names):
            raise ValueError("the queue's submissions and batches must name the lease holder")
        self.queue, self.leases, self.batches, self.every_s = queue, leases, batches, every_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="recovery", daemon=True)

    def start(self) -> SubmissionRecovery:
        # Our lease first (taken at once by watch): from now on nobody takes our submissions.
        self.leases.watch(replica_lease_key(self.leases.holder), lambda held: None)
        self.recover()
        self.recover_batches()
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def recover(self) -> list[int]:
        """Take over every orphaned submission now; their ids."""
        store, me = self.queue.store, self.leases.holder
        live = self._live()
        taken = []
        for record in unfinished_submissions(store):
            if record.worker == me or replica_lease_key(record.worker or "") in live:
                continue
            if not claim_submission(store, record.id, was=record.worker, worker=me):
                continue  # another replica was quicker
            mission = store.mission(record.mission_id)
            request = stored_request(
                mission.content, mission.format, mission.name or "mission", record
            )
            log.info(
                "assessment %d: taken over from %s", record.id, record.worker or "a dead replica"
            )
            self.queue.resume(record.id, request)
            taken.append(record.id)
        return taken

    def recover_batches(self) -> list[int]:
        """Take over every running batch of a dead replica now; their ids."""
        if self.batches is None:
            return []
        store, me, live = self.queue.store, self.leases.holder, self._live()
        taken = []
        for batch in store.running_batches():
            was = batch.worker or ""
            if was == me or replica_lease_key(was) in live:
                continue
            if store.claim_batch(batch.id, was=was, worker=me):  # else another was quicker
                log.info("batch %d: taken over from %s", batch.id, was)
                self.batches.resume(batch.id)
                taken.append(batch.id)
        return taken

    def _live(self) -> set[str]:
        return live_replicas(self.queue.store)

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            try:
                self.recover()
                self.recover_batches()
            except SQLAlchemyError as error:  # the database is away: try again later
                log.warning("recovery: %s", type(error).__name__)

"""Batch assessment of many missions as Dask tasks (one task per mission)."""

from prreach_gcs.batch.run import BatchReport, local_client, run_batch
from prreach_gcs.batch.tasks import MissionOutcome, assess_text

__all__ = ["BatchReport", "MissionOutcome", "assess_text", "local_client", "run_batch"]

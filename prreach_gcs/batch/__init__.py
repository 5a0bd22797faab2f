"""Batch assessment of many missions as Dask tasks (one task per mission)."""

from prreach_gcs.batch.run import (
    BatchReport,
    MissionSource,
    close_client,
    connect,
    local_client,
    read_sources,
    request_sources,
    run_batch,
    start_batch,
    write_summary,
)
from prreach_gcs.batch.tasks import MissionOutcome, assess_text

__all__ = [
    "BatchReport",
    "MissionOutcome",
    "MissionSource",
    "assess_text",
    "close_client",
    "connect",
    "local_client",
    "read_sources",
    "request_sources",
    "run_batch",
    "start_batch",
    "write_summary",
]

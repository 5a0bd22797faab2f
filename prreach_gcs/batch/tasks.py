"""What a Dask worker runs: one mission's assessment from the file's text.

Workers get the text, not a path, so a worker on another host needs no shared file system;
the hazard map arrives once per worker (scattered by :func:`prreach_gcs.batch.run_batch`).
The assessment is :func:`prreach_gcs.service.assessment.assess_mission`, the same call as
``prreach-gcs assess`` (with a ``.plan``'s geofence), so a batch's figures and verdicts are that
command's.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from distributed import get_worker

from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.mission import parse_mission
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, assess_mission
from prreach_gcs.service.fence_check import plan_fence

__all__ = ["STARTED_TOPIC", "MissionOutcome", "announced", "assess_text", "file_sha256", "naming"]

STARTED_TOPIC = "prreach-batch-started"  # a worker logs an item id there as it starts it


@dataclass(frozen=True)
class MissionOutcome:
    """One mission of a batch: its assessment, or the one-line reason it has none."""

    file: str
    sha256: str | None  # None: the file could not be read
    assessment: MissionAssessment | None = None
    error: str | None = None

    def summary(self) -> dict[str, object]:
        """The entry of ``summary.json``: file, sha256, verdict, risk, error."""
        assessment = self.assessment
        return {
            "file": self.file,
            "sha256": self.sha256,
            "verdict": None if assessment is None else assessment.verdict.value,
            "risk": None if assessment is None else assessment.risk,
            "error": self.error,
        }


def file_sha256(text: str) -> str:
    """The sha256 the store files a mission's text under."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def assess_text(
    file: str,
    text: str,
    named: NamedMap,
    config: AssessmentConfig,
    cruise_speed_m_s: float,
) -> MissionOutcome:
    """Assess the mission file ``file`` whose content is ``text``; bad input is an outcome
    with ``error`` set, never an exception, so one bad file cannot stop a batch."""
    sha256 = file_sha256(text)
    try:
        mission = parse_mission(text, source=file, cruise_speed_m_s=cruise_speed_m_s)
        assessment = assess_mission(
            mission, named.maps, named.frame, config=config, map_name=named.name,
            fence=plan_fence(text),  # a .plan's geoFence section, if any
        )  # fmt: skip
    except ValueError as error:  # bad mission files and degenerate geometry (the engine's
        # errors subclass ValueError or RuntimeError; other failures fail the task, and the
        # driver records them just the same)
        return MissionOutcome(file, sha256, error=naming(file, error))
    return MissionOutcome(file, sha256, assessment=assessment)


def announced(
    topic: str,
    item_id: int,
    file: str,
    text: str,
    named: NamedMap,
    config: AssessmentConfig,
    cruise_speed_m_s: float,
) -> MissionOutcome:
    """:func:`assess_text`, after telling the driver (on event ``topic``) that batch item
    ``item_id`` is running."""
    get_worker().log_event(topic, item_id)
    return assess_text(file, text, named, config, cruise_speed_m_s)


def naming(file: str, error: BaseException) -> str:
    """``error`` in one line that starts with the file it is about."""
    reason = error.strerror if isinstance(error, OSError) and error.strerror else str(error)
    text = " ".join(reason.split()) or type(error).__name__
    return text if text.startswith(file) else f"{file}: {text}"

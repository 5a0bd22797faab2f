"""``/assessments/{id}/hazard-map``: the hazard map an assessment was scored on, as a web-map
overlay (bounds, palette, and per outcome its scale and a PNG as a ``data:`` URL).

Scoped like the assessment itself (another organisation's is 404).  Only the named maps with a
geographic frame are served (``service.jobs.API_MAPS``), each loaded and drawn once per process.
"""

from __future__ import annotations

import base64
from functools import lru_cache

import anyio
from fastapi import APIRouter

from prreach_gcs.api.deps import Reader, StoreDep
from prreach_gcs.api.params import RecordId
from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.schemas import HazardMapPublic, MapLayer
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.registry import load_map
from prreach_gcs.report.overlay import overlay_legend, overlay_png
from prreach_gcs.service.jobs import API_MAPS
from prreach_gcs.store import Assessment, AssessmentStatus
from prreach_gcs.store.queries import find

router = APIRouter(prefix="/assessments", tags=["assessments"])


@lru_cache(maxsize=len(API_MAPS))
def hazard_map_overlay(name: str) -> HazardMapPublic:
    """The overlay of the registry's map ``name`` (:class:`MapDataError` when it has none)."""
    named = load_map(name)
    legend = overlay_legend(named)
    layers = {
        outcome: MapLayer(**layer, image=_data_url(overlay_png(named, outcome)))
        for outcome, layer in legend.pop("layers").items()
    }
    return HazardMapPublic(**legend, layers=layers)


def _data_url(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


@router.get(
    "/{assessment_id}/hazard-map",
    summary="The hazard map the assessment was scored on, as a web-map overlay",
)
async def get_hazard_map(
    assessment_id: RecordId, caller: Reader, store: StoreDep
) -> HazardMapPublic:
    record = await anyio.to_thread.run_sync(find, store, Assessment, assessment_id, caller.scope)
    if record.status is not AssessmentStatus.DONE:
        raise ProblemError(404, f"assessment {assessment_id} is {record.status.value}, not done")
    # Its document names the map (one without a name was scored on the embedded default).
    name = (record.result or {}).get("map", "default")
    if name not in API_MAPS:
        raise ProblemError(
            404, f"assessment {assessment_id} used map {name!r}, which is not served"
        )
    try:
        return await anyio.to_thread.run_sync(hazard_map_overlay, name)
    except MapDataError as error:
        raise ProblemError(404, f"assessment {assessment_id}'s map: {error}") from error

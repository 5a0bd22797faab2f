"""``/maps``: the named hazard maps as web-map overlays (legend JSON and one PNG per outcome).

Only the registry's names are served (never a file path), each loaded once per process.
"""

from __future__ import annotations

from functools import lru_cache

import anyio
from fastapi import APIRouter, Response

from prreach_gcs.api.deps import Reader
from prreach_gcs.api.problems import ProblemError
from prreach_gcs.api.schemas import API_PREFIX, HazardMapPublic, MapLayer
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.overlay import overlay_legend, overlay_png
from prreach_gcs.maps.registry import MAP_NAMES, NamedMap, load_map

router = APIRouter(prefix="/maps", tags=["maps"])


@lru_cache(maxsize=len(MAP_NAMES))
def _named(name: str) -> NamedMap:
    return load_map(name)


def _load(name: str) -> NamedMap:
    if name not in MAP_NAMES:
        raise ProblemError(404, f"no hazard map {name!r} (maps: {', '.join(MAP_NAMES)})")
    try:
        return _named(name)
    except MapDataError as error:
        raise ProblemError(404, str(error)) from error


@router.get("/{name}", summary="A hazard map's overlay: bounds, palette and layers")
async def get_map(name: str, caller: Reader) -> HazardMapPublic:
    named = await anyio.to_thread.run_sync(_load, name)
    try:
        legend = overlay_legend(named)
    except MapDataError as error:
        raise ProblemError(422, str(error)) from error
    base = f"{API_PREFIX}/maps/{name}"
    layers = {
        outcome: MapLayer(**layer, image=f"{base}/{outcome}.png")
        for outcome, layer in legend.pop("layers").items()
    }
    return HazardMapPublic(**legend, layers=layers)


@router.get(
    "/{name}/{outcome}.png",
    summary="One outcome's layer as a PNG",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "the layer"}},
)
async def get_map_image(name: str, outcome: str, caller: Reader) -> Response:
    named = await anyio.to_thread.run_sync(_load, name)
    try:
        image = await anyio.to_thread.run_sync(overlay_png, named, outcome)
    except MapDataError as error:
        raise ProblemError(404, str(error)) from error
    return Response(
        image, media_type="image/png", headers={"Cache-Control": "private, max-age=3600"}
    )

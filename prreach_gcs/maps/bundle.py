"""Map bundles: a few grid maps on one extent and frame, in one ``.npz`` file.

The embedded default map (``prreach_gcs/data/default_map.npz``) is a bundle; so is anything
``scripts/build_default_map.py`` writes.  Layout (no pickles, so loading is safe):

* ``extent``: ``(xmin, xmax, ymin, ymax)`` in the local frame (x = north, y = east, m);
* ``home``: ``(lat_deg, lon_deg, alt_m)`` of the frame's origin, or empty for map units;
* ``map_<outcome>``: ``values[iy, ix]`` of each outcome's grid (rows from low y);
* ``meta``: a JSON string (name, description, units, cell size, models, sources).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from prreach_gcs.engine.hazard import Bounds, GridMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.inputs import MAX_MAP_FILE_BYTES, FileTooLargeError, check_file_size
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.grids import check_lambda

__all__ = ["MapBundle", "load_bundle", "save_bundle"]

_PREFIX = "map_"


@dataclass(frozen=True)
class MapBundle:
    """Grid maps by outcome (``"person"``, ``"building"``) sharing one extent and frame."""

    maps: Mapping[str, GridMap]
    extent: Bounds
    frame: LocalFrame | None
    meta: Mapping[str, object] = field(default_factory=dict)


def save_bundle(path: str | Path, bundle: MapBundle, *, dtype: str = "float32") -> None:
    """Write ``bundle``; ``float32`` halves the file and keeps 7 significant digits."""
    frame = bundle.frame
    home = [] if frame is None else [frame.lat_deg, frame.lon_deg, frame.alt_m]
    arrays = {f"{_PREFIX}{name}": grid.values.astype(dtype) for name, grid in bundle.maps.items()}
    np.savez_compressed(
        path,
        extent=np.asarray(bundle.extent, dtype=float),
        home=np.asarray(home, dtype=float),
        meta=np.array(json.dumps(dict(bundle.meta), sort_keys=True)),
        **arrays,
    )


def load_bundle(path: str | Path) -> MapBundle:
    """Read a bundle written by :func:`save_bundle`."""
    source = str(path)
    try:
        check_file_size(source, MAX_MAP_FILE_BYTES)
        with np.load(source, allow_pickle=False) as data:
            _check_unpacked_size(source, data)
            contents = {name: data[name] for name in data.files}
    except (OSError, ValueError) as error:
        raise MapDataError(f"{source}: not a readable map bundle ({error})") from error
    for required in ("extent", "home", "meta"):
        if required not in contents:
            raise MapDataError(f"{source}: missing field {required!r}")
    extent = tuple(float(v) for v in _grid_values(source, "extent", contents["extent"], ndim=1))
    if len(extent) != 4 or not all(map(math.isfinite, extent)):
        raise MapDataError(f"{source}: field 'extent' must hold 4 finite numbers")
    maps = {
        name[len(_PREFIX) :]: GridMap(
            extent, check_lambda(f"{source}: {name}", _grid_values(source, name, values))
        )
        for name, values in contents.items()
        if name.startswith(_PREFIX)
    }
    if not maps:
        raise MapDataError(f"{source}: no 'map_<outcome>' arrays")
    home = contents["home"]
    frame = LocalFrame(*(float(v) for v in home)) if home.size else None
    try:
        meta = json.loads(str(contents["meta"]))
    except ValueError as error:
        raise MapDataError(f"{source}: field 'meta' is not JSON ({error})") from error
    return MapBundle(maps=maps, extent=extent, frame=frame, meta=meta)


def _check_unpacked_size(source: str, data: np.lib.npyio.NpzFile) -> None:
    """A compressed bundle must not unpack past the limit either (a zip bomb)."""
    unpacked = sum(info.file_size for info in data.zip.infolist())
    if unpacked > MAX_MAP_FILE_BYTES:
        raise FileTooLargeError(
            f"{source}: unpacks to over the size limit of {MAX_MAP_FILE_BYTES / 2**20:g} MiB"
        )


def _grid_values(source: str, name: str, values: np.ndarray, ndim: int = 2) -> np.ndarray:
    if values.ndim != ndim or not np.issubdtype(values.dtype, np.number):
        raise MapDataError(
            f"{source}: field {name!r} must be a {ndim}-D numeric array, got {values.dtype} "
            f"{values.shape}"
        )
    return values.astype(float)

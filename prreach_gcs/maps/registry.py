"""Named hazard maps: ``paper``, ``philadelphia``, ``default``, or a bundle file by path.

* ``paper``: the two 6 x 5 grids of the PRReach authors' prototype, as given (already
  normalised), over x in [1, 5], y in [1, 6] map units: the embedded bundle
  ``prreach_gcs/data/paper_map.npz`` (written by ``scripts/build_paper_map.py``), or the CSVs
  of a data directory when one is given.
* ``philadelphia``: census population and OSM buildings over Center City East, exact
  polygon maps (or grids of ``cell_m``) in the local frame at Washington Square.
* ``default``: the embedded grid bundle ``prreach_gcs/data/default_map.npz``, derived from the
  same data by ``scripts/build_default_map.py``; needs no data directory.

The data directory is the ``data_dir`` argument, else ``$PRREACH_DATA_DIR``; the package never
looks outside itself for one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from prreach_gcs.engine.hazard import Bounds, HazardMap
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.bundle import load_bundle
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.grids import load_grid_csv
from prreach_gcs.maps.lambdas import SORA_CRITICAL_AREA_1M_M2

__all__ = [
    "DATA_ENV",
    "DEFAULT_MAP_FILE",
    "MAP_NAMES",
    "PAPER_DESCRIPTION",
    "PAPER_EXTENT",
    "PAPER_MAP_FILE",
    "NamedMap",
    "data_root",
    "load_map",
]

MAP_NAMES = ("paper", "philadelphia", "default")
DATA_ENV = "PRREACH_DATA_DIR"
PAPER_EXTENT: Bounds = (1.0, 5.0, 1.0, 6.0)
PAPER_DESCRIPTION = "PRReach authors' 6 x 5 population and building grids, used as given"
PACKAGE_DATA = Path(__file__).resolve().parent.parent / "data"
DEFAULT_MAP_FILE = PACKAGE_DATA / "default_map.npz"
PAPER_MAP_FILE = PACKAGE_DATA / "paper_map.npz"


@dataclass(frozen=True)
class NamedMap:
    """One hazard map per outcome, with the frame and units their coordinates are in."""

    name: str
    maps: Mapping[str, HazardMap]
    extent: Bounds
    frame: LocalFrame | None
    units: str
    description: str
    meta: Mapping[str, object] = field(default_factory=dict)


def data_root(data_dir: str | Path | None = None) -> Path | None:
    """The data directory: ``data_dir``, else ``$PRREACH_DATA_DIR``, else none."""
    if data_dir is not None:
        return Path(data_dir)
    override = os.environ.get(DATA_ENV)
    return Path(override) if override else None


def load_map(
    spec: str,
    *,
    data_dir: str | Path | None = None,
    cell_m: float | None = None,
    critical_area_m2: float = SORA_CRITICAL_AREA_1M_M2,
) -> NamedMap:
    """The map named ``spec`` (one of :data:`MAP_NAMES`) or the bundle file at path ``spec``.

    ``cell_m`` and ``critical_area_m2`` apply to ``philadelphia`` only (the others are grids
    fixed at build time).
    """
    if spec == "paper":
        root = data_root(data_dir)
        return _bundle("paper", PAPER_MAP_FILE) if root is None else _paper(root)
    if spec == "philadelphia":
        return _philadelphia(data_root(data_dir), cell_m, critical_area_m2)
    if spec == "default":
        return _bundle("default", DEFAULT_MAP_FILE)
    path = Path(spec)
    if path.suffix == ".npz":
        return _bundle(path.stem, path)
    raise MapDataError(
        f"unknown map {spec!r}: use one of {', '.join(MAP_NAMES)} or the path of a .npz map bundle"
    )


def _require(root: Path | None, name: str) -> Path:
    if root is None:
        raise MapDataError(
            f"{name}: no data directory; set ${DATA_ENV} to the data directory, "
            "or use --map default"
        )
    path = root / name
    if not path.is_file():
        raise MapDataError(
            f"{path}: no such file; set ${DATA_ENV} to the data directory, or use --map default"
        )
    return path


def _paper(root: Path) -> NamedMap:
    maps = {
        outcome: load_grid_csv(_require(root, f"prreach-paper/{stem}_density.csv"), PAPER_EXTENT)
        for outcome, stem in (("person", "pop"), ("building", "building"))
    }
    return NamedMap(
        name="paper",
        maps=maps,
        extent=PAPER_EXTENT,
        frame=None,
        units="map units",
        description=PAPER_DESCRIPTION,
    )


def _philadelphia(root: Path | None, cell_m: float | None, critical_area_m2: float) -> NamedMap:
    frame = phl.philadelphia_frame()
    extent = phl.window_extent(frame, phl.CENTER_CITY_EAST_LONLAT)
    person = phl.person_map(
        _require(root, phl.BLOCK_GROUPS_FILE),
        frame,
        extent,
        critical_area_m2=critical_area_m2,
        cell_m=cell_m,
    )
    building = phl.building_map(
        _require(root, phl.OSM_BUILDINGS_FILE), frame, extent, cell_m=cell_m
    )
    return NamedMap(
        name="philadelphia",
        maps={"person": person, "building": building},
        extent=extent,
        frame=frame,
        units="m",
        description="Center City East: ACS 2018-2022 population by block group, OSM buildings",
        meta={"critical_area_m2": critical_area_m2, "cell_m": cell_m},
    )


def _bundle(name: str, path: Path) -> NamedMap:
    bundle = load_bundle(path)
    return NamedMap(
        name=name,
        maps=dict(bundle.maps),
        extent=bundle.extent,
        frame=bundle.frame,
        units=str(bundle.meta.get("units", "m" if bundle.frame is not None else "map units")),
        description=str(bundle.meta.get("description", f"map bundle {path}")),
        meta=bundle.meta,
    )

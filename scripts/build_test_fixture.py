"""Derive the small Philadelphia test fixture ``tests/data/`` from the shared data.

The fixture is laid out like the shared data directory, so every loader reads it unchanged:

* ``philadelphia/philadelphia_block_groups.geojson``: the block groups touching Center City
  East (census fields only: GEOID, NAMELSAD, ALAND, AWATER, total_pop);
* ``philadelphia/buildings_osm_center_city_east.geojson`` and
  ``philadelphia/buildings_li_center_city_core.geojson``: the OSM and LI footprints touching
  :data:`BUILDING_BOX` around ``missions/center_city_east_short_hop.plan``, plus every invalid
  or empty footprint of the source (so that the loaders' repairs are exercised);
* ``prreach-paper/*.csv``: the paper's two grids, as given;
* ``README.md``: sources, licences, the box, counts and the inputs' sha256.

    python scripts/build_test_fixture.py [--data-dir DIR] [--out tests/data]
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import shapely
from shared_data import PROJECT_ROOT, sha256, shared_data_dir

from prreach_gcs.maps import philadelphia as phl

# lon/lat box of about 770 m x 670 m from City Hall east and south, around the short hop.
BUILDING_BOX = (-75.1665, 39.9475, -75.1575, 39.9535)
BLOCK_GROUP_FIELDS = ("GEOID", "NAMELSAD", "ALAND", "AWATER", "total_pop")
PAPER_FILES = ("prreach-paper/pop_density.csv", "prreach-paper/building_density.csv")

README = """# Test fixture: a corner of Center City East, Philadelphia

Written by `scripts/build_test_fixture.py` from the shared data directory; do not edit by hand.
Laid out like that directory, so the tests read it with the same loaders. Where the full data
directory is present, the tests run on both.

* `{groups_file}`: the {groups} census block groups touching Center City East
  (lon -75.1665..-75.1425, lat 39.9385..39.9535), fields {fields}; total population {pop}.
* `{osm_file}`: {osm} OpenStreetMap footprints ({parking} flagged `is_parking`) touching the
  box lon {x0}..{x1}, lat {y0}..{y1} around `missions/center_city_east_short_hop.plan`, plus
  the source's invalid or empty ones.
* `{li_file}`: {li} City of Philadelphia LI footprints touching the same box, plus the
  source's invalid ones.
* `prreach-paper/*.csv`: the PRReach authors' two 6 x 5 grids (github.com/sabotagelab/PRREACH).

## Sources and licences

* Block groups: U.S. Census Bureau, TIGER/Line 2022 outlines and ACS 2018-2022 5-year total
  population (table B01003); U.S. Government work, public domain.
* OSM footprints: (c) OpenStreetMap contributors, Open Database License (ODbL) 1.0,
  <https://www.openstreetmap.org/copyright>. This extract is a Derivative Database of
  OpenStreetMap, offered under the ODbL 1.0 as well; the project's licence does not apply to it.
* LI footprints: City of Philadelphia, LI_BUILDING_FOOTPRINTS, OpenDataPhilly terms of use.
* Paper grids: data published by the PRReach paper's authors with their prototype.

## Inputs (sha256)

{inputs}
"""


def _subset(source: Path, keep, fields: tuple[str, ...] | None = None) -> dict:
    collection = json.loads(source.read_text(encoding="utf-8"))
    features = [f for f in collection["features"] if keep(shapely.geometry.shape(f["geometry"]))]
    if fields is not None:
        for feature in features:
            feature["properties"] = {k: feature["properties"][k] for k in fields}
    header = {k: v for k, v in collection.items() if k not in ("features", "bbox")}
    return {**header, "features": features}


def _touches(box: tuple[float, float, float, float]):
    window = shapely.box(*box)
    return lambda geometry: geometry.intersects(window)


def _touches_or_broken(box: tuple[float, float, float, float]):
    touches = _touches(box)
    return lambda g: touches(g) or not g.is_valid or g.area == 0.0


def _write(path: Path, collection: dict) -> int:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(collection, separators=(",", ":")) + "\n", encoding="utf-8")
    return len(collection["features"])


def build(root: Path, out: Path) -> None:
    groups = _subset(
        root / phl.BLOCK_GROUPS_FILE, _touches(phl.CENTER_CITY_EAST_LONLAT), BLOCK_GROUP_FIELDS
    )
    osm = _subset(root / phl.OSM_BUILDINGS_FILE, _touches_or_broken(BUILDING_BOX))
    li = _subset(root / phl.LI_BUILDINGS_FILE, _touches_or_broken(BUILDING_BOX))
    counts = {
        "groups": _write(out / phl.BLOCK_GROUPS_FILE, groups),
        "osm": _write(out / phl.OSM_BUILDINGS_FILE, osm),
        "li": _write(out / phl.LI_BUILDINGS_FILE, li),
    }
    for name in PAPER_FILES:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / name, out / name)
    sources = (phl.BLOCK_GROUPS_FILE, phl.OSM_BUILDINGS_FILE, phl.LI_BUILDINGS_FILE, *PAPER_FILES)
    x0, y0, x1, y1 = BUILDING_BOX
    (out / "README.md").write_text(
        README.format(
            groups_file=phl.BLOCK_GROUPS_FILE,
            osm_file=phl.OSM_BUILDINGS_FILE,
            li_file=phl.LI_BUILDINGS_FILE,
            fields=", ".join(BLOCK_GROUP_FIELDS),
            pop=sum(f["properties"]["total_pop"] for f in groups["features"]),
            parking=sum(bool(f["properties"].get("is_parking")) for f in osm["features"]),
            x0=x0,
            x1=x1,
            y0=y0,
            y1=y1,
            inputs="\n".join(f"* `{name}`: `{sha256(root / name)}`" for name in sources),
            **counts,
        ),
        encoding="utf-8",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=shared_data_dir(), help="shared data")
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "tests" / "data")
    args = parser.parse_args()
    build(args.data_dir, args.out)
    size = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
    print(f"wrote {args.out} ({size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()

"""Derive the embedded default hazard map from the shared Philadelphia data.

Writes ``prreach_gcs/data/default_map.npz`` (a map bundle: person lambda and building coverage
on 25 m cells over Center City East, in the local frame at Washington Square) and
``prreach_gcs/data/default_map_provenance.md``.  The output is a derived aggregate of the
census and OpenStreetMap inputs, made with the project's own code; re-run this script after
changing the lambda models or the window:

    python scripts/build_default_map.py [--data-dir DIR] [--cell-m 25]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from shared_data import sha256, shared_data_dir

from prreach_gcs.maps import philadelphia as phl
from prreach_gcs.maps.bundle import MapBundle, save_bundle
from prreach_gcs.maps.lambdas import SORA_CRITICAL_AREA_1M_M2
from prreach_gcs.maps.registry import DEFAULT_MAP_FILE

PROVENANCE = """# Provenance of `default_map.npz`

Derived by `scripts/build_default_map.py` with the project's own code (`prreach_gcs.maps`).
It is an aggregate on {cell_m:g} m cells ({ny} x {nx}) over Center City East, Philadelphia
(lon -75.1665..-75.1425, lat 39.9385..39.9535), in the local NED frame at home
lat {lat}, lon {lon} (x = north, y = east, metres), extent {extent}.

* `map_person`: lambda = 1 - exp(-density * {area:g} m^2), the area-weighted mean per cell.
  Source: U.S. Census Bureau, ACS 2018-2022 5-year total population (table B01003) by 2022
  TIGER/Line block group; density = total_pop / ALAND.
* `map_building`: fraction of the cell covered by building footprints (parking excluded).
  Source: OpenStreetMap building=* polygons.

## Inputs (sha256)

{inputs}

## Licences

* Census data: U.S. Government work, public domain.
* Building footprints: (c) OpenStreetMap contributors, Open Database License (ODbL) 1.0,
  <https://www.openstreetmap.org/copyright>.  The building grid is a Derivative Database of
  OpenStreetMap: it is offered under the ODbL 1.0 as well (share-alike), with this
  attribution.  The rest of the project's licence does not apply to this file.
"""


def build(root: Path, cell_m: float, out: Path) -> MapBundle:
    frame = phl.philadelphia_frame()
    extent = phl.window_extent(frame, phl.CENTER_CITY_EAST_LONLAT)
    person = phl.person_map(root / phl.BLOCK_GROUPS_FILE, frame, extent, cell_m=cell_m)
    building = phl.building_map(root / phl.OSM_BUILDINGS_FILE, frame, extent, cell_m=cell_m)
    meta = {
        "name": "default",
        "description": (
            f"Center City East, Philadelphia, {cell_m:g} m cells: ACS 2018-2022 population "
            "(person lambda, SORA critical area) and OSM building coverage"
        ),
        "units": "m",
        "cell_m": cell_m,
        "critical_area_m2": SORA_CRITICAL_AREA_1M_M2,
        "sources": "U.S. Census Bureau (public domain); (c) OpenStreetMap contributors, ODbL 1.0",
    }
    bundle = MapBundle(
        maps={"person": person, "building": building}, extent=extent, frame=frame, meta=meta
    )
    save_bundle(out, bundle)
    inputs = "\n".join(
        f"* `{name}`: `{sha256(root / name)}`"
        for name in (phl.BLOCK_GROUPS_FILE, phl.OSM_BUILDINGS_FILE)
    )
    ny, nx = person.values.shape
    out.with_name("default_map_provenance.md").write_text(
        PROVENANCE.format(
            cell_m=cell_m,
            ny=ny,
            nx=nx,
            lat=frame.lat_deg,
            lon=frame.lon_deg,
            extent=tuple(round(v, 1) for v in extent),
            area=SORA_CRITICAL_AREA_1M_M2,
            inputs=inputs,
        ),
        encoding="utf-8",
    )
    return bundle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=shared_data_dir(), help="shared data")
    parser.add_argument("--cell-m", type=float, default=25.0, help="cell size in metres")
    parser.add_argument("--out", type=Path, default=DEFAULT_MAP_FILE, help="bundle to write")
    args = parser.parse_args()
    bundle = build(args.data_dir, args.cell_m, args.out)
    shape = bundle.maps["person"].values.shape
    size_kib = args.out.stat().st_size / 1024
    print(f"wrote {args.out} ({size_kib:.0f} KiB, {shape[0]} x {shape[1]} cells)")


if __name__ == "__main__":
    main()

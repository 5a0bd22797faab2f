"""Embed the PRReach paper's two 6 x 5 hazard grids as a map bundle in the package.

Writes ``prreach_gcs/data/paper_map.npz`` (``map_person`` from ``pop_density.csv``,
``map_building`` from ``building_density.csv``, values as given, in float64) and
``prreach_gcs/data/paper_map_provenance.md``:

    python scripts/build_paper_map.py [--data-dir DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from shared_data import sha256, shared_data_dir

from prreach_gcs.maps.bundle import MapBundle, save_bundle
from prreach_gcs.maps.registry import PAPER_DESCRIPTION, PAPER_MAP_FILE, load_map

INPUTS = ("prreach-paper/pop_density.csv", "prreach-paper/building_density.csv")

PROVENANCE = """# Provenance of `paper_map.npz`

Written by `scripts/build_paper_map.py`. It holds, unchanged (float64), the two hazard grids the
PRReach paper's authors (Fronda, Narayanan, Ananna, Weber, Abbas) use in their public prototype,
the GitHub repository sabotagelab/PRREACH: population density (`map_person`, from
`pop_density.csv`) and building density (`map_building`, from `building_density.csv`) of
Philadelphia city blocks aggregated to 6 rows x 5 columns. Rows run from low y (the authors
draw them with origin='lower') over the extent x in [1, 5], y in [1, 6] map units; no
geographic frame.

## Inputs (sha256)

{inputs}

## Licence

The values are data published by the paper's authors with their prototype; they are embedded
here, unmodified, so that the paper's experiments can be reproduced on the paper's own inputs.
"""


def build(root: Path, out: Path) -> MapBundle:
    paper = load_map("paper", data_dir=root)
    meta = {
        "name": "paper",
        "description": PAPER_DESCRIPTION,
        "units": paper.units,
        "sources": "PRReach authors' prototype, github.com/sabotagelab/PRREACH",
    }
    bundle = MapBundle(maps=dict(paper.maps), extent=paper.extent, frame=None, meta=meta)
    save_bundle(out, bundle, dtype="float64")
    inputs = "\n".join(f"* `{name}`: `{sha256(root / name)}`" for name in INPUTS)
    out.with_name(f"{out.stem}_provenance.md").write_text(
        PROVENANCE.format(inputs=inputs), encoding="utf-8"
    )
    return bundle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, default=shared_data_dir(), help="shared data")
    parser.add_argument("--out", type=Path, default=PAPER_MAP_FILE, help="bundle to write")
    args = parser.parse_args()
    build(args.data_dir, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()

"""Each cause's whole-mission risk on the sample missions, ``uniform`` against ``city``.

    python scripts/cause_table.py [--no-gains] [MISSION ...]

Per mission and cause: the risk (person or building, ``1 - prod (1 - q p_k)``) with the
nominal gains under each hazard model and its change, then why: the footprints' mean
half-width over a window (a step's risk is the mean density over its footprint), the nominal
gains' least rotor headroom under the city model, whether the cause's PRR-offline gains
are verified (city: only without saturation) and their least rotor headroom.  The map is the
default one (Center City East).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from prreach_gcs.domain import HAZARD_CAUSES, Cause
from prreach_gcs.engine.reach import footprints, reach_operators
from prreach_gcs.maps.registry import load_map
from prreach_gcs.mission import load_mission
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, assess_mission

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted((ROOT / "missions").glob("*.plan"))


def cause_risk(assessment: MissionAssessment, gains: str, cause: Cause) -> float:
    return 1.0 - assessment.cause_success(gains, cause)


def mean_half_width_m(assessment: MissionAssessment, cause: Cause) -> float:
    """Mean over a full window's steps of the footprint's larger half-extent."""
    case = assessment.cases[cause]
    half = case.footprint_half_widths(assessment.K_nominal)[1:]
    return float(half.max(axis=1).mean())


def mean_offset_m(assessment: MissionAssessment, cause: Cause) -> float:
    """Mean over window 0's steps of the footprint centre's distance from the reference (the
    deficient rotor's lost wrench and the mean wind push it off)."""
    case = assessment.cases[cause]
    conops = case.window(0).conops
    fp = footprints(reach_operators(case.model.A - case.model.B @ assessment.K_nominal,
                                    case.model.Bw, conops), conops)  # fmt: skip
    return float(np.linalg.norm(fp.centers - conops.reference_xy, axis=1)[1:].mean())


def verified(assessment: MissionAssessment, cause: Cause) -> str:
    sets = [g for g in assessment.gain_sets if g.cause is cause]
    return "/".join("yes" if g.verified else "no" for g in sets) or "-"


def prr_headroom(assessment: MissionAssessment, cause: Cause) -> str:
    """The PRR-offline sets' least rotor headroom over every window, per outcome (city)."""
    sets = [g for g in assessment.gain_sets if g.cause is cause]
    return "/".join("-" if g.rotor_headroom_n is None else f"{g.rotor_headroom_n:.3f}"
                    for g in sets) or "-"  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("missions", nargs="*", type=Path, default=MISSIONS)
    parser.add_argument("--no-gains", action="store_true", help="skip the PRR-offline solves")
    args = parser.parse_args()
    named = load_map("default")
    print(
        "| mission | cause | risk uniform | risk city | change | half-width m uniform -> "
        "city | centre offset m uniform -> city | K_nom rotor headroom N (city) | "
        "PRR verified person/building uniform; city | PRR rotor headroom N person/building "
        "(city) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip
    for path in args.missions:
        mission = load_mission(path)
        results = {
            model: assess_mission(
                mission,
                named.maps,
                named.frame,
                config=AssessmentConfig(hazard_model=model, solve_gains=not args.no_gains),
            )
            for model in ("uniform", "city")
        }
        uniform, city = results["uniform"], results["city"]
        for cause in HAZARD_CAUSES:
            before, after = (cause_risk(r, "nominal", cause) for r in (uniform, city))
            headroom = city.cases[cause].rotor_headroom_n(city.K_nominal)
            widths = " -> ".join(f"{mean_half_width_m(r, cause):.2f}" for r in (uniform, city))
            offsets = " -> ".join(f"{mean_offset_m(r, cause):.2f}" for r in (uniform, city))
            print(f"| {path.stem} | {cause} | {before:.4e} | {after:.4e} | "
                  f"{(after / before - 1) * 100:+.2f} % | {widths} | {offsets} | {headroom:.3f} | "
                  f"{verified(uniform, cause)}; {verified(city, cause)} | "
                  f"{prr_headroom(city, cause)} |")  # fmt: skip
        spread = [cause_risk(city, "nominal", c) for c in HAZARD_CAUSES]
        print(
            f"| {path.stem} | (spread of the causes, city) | | | "
            f"{(max(spread) / min(spread) - 1) * 100:.2f} % | | | | | |"
        )
    print(
        f"\nmap: default; wind {AssessmentConfig().wind_m_s} m/s (city: W20); "
        f"loss of control {AssessmentConfig().loss_of_control_per_h} /h for every cause"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``prreach-gcs assess``: the operator's pre-flight check of a ``.plan`` or WPL mission.

Prints risk per leg, per hazard cause and per outcome, the overall success probability, the
verdict against the threshold and the PRR-offline gain sets; optionally writes the full JSON,
a plot, and stores everything in the database.  Exit code: 0 accept, 1 reject, 2 error.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from prreach_gcs.commands.paths import check_output_file
from prreach_gcs.domain import Verdict
from prreach_gcs.engine.cause_models import HAZARD_MODELS
from prreach_gcs.engine.dynamics import PAPER_WIND
from prreach_gcs.engine.errors import EngineError
from prreach_gcs.maps.errors import MapDataError
from prreach_gcs.maps.registry import NamedMap, load_map
from prreach_gcs.mission import (
    DEFAULT_CRUISE_SPEED_M_S,
    Mission,
    MissionError,
    file_format,
    load_mission,
)
from prreach_gcs.mission.plan import write_plan
from prreach_gcs.planning.settings import SuggestSettings
from prreach_gcs.service.assessment import AssessmentConfig, MissionAssessment, assess_mission
from prreach_gcs.service.fence_check import fence_line, plan_fence

if TYPE_CHECKING:  # the store (SQLAlchemy, ~1 s of start-up) loads only with --db
    from prreach_gcs.store import Store

EXIT_ACCEPT, EXIT_REJECT, EXIT_ERROR = 0, 1, 2
DEFAULTS = AssessmentConfig()


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Assess a QGroundControl .plan or QGC WPL 110 mission over a hazard map: risk per "
        "leg, hazard cause and outcome, success probability, verdict and PRR-offline gains. "
        "Exit code 0 when the risk is within the threshold, 1 when not, 2 on error."
    )
    parser.add_argument("mission", help="mission file (.plan JSON or QGC WPL 110 text)")
    add_assessment_options(parser)
    parser.add_argument("--json", metavar="OUT", help="write the full assessment ('-' = stdout)")
    parser.add_argument("--plot", metavar="OUT.png", help="plot map, mission and reach sets")
    parser.add_argument(
        "--db",
        metavar="URL",
        help="also store mission, assessment and gain sets (SQLAlchemy URL or SQLite file path)",
    )
    parser.add_argument(
        "--suggest",
        metavar="OUT.plan",
        help="search a lower-risk route that keeps take-off, landing and fixed waypoints "
        "(docs/planning.md) and write the best variant as a QGroundControl .plan",
    )
    parser.add_argument(
        "--corridor",
        type=float,
        metavar="M",
        default=SuggestSettings().corridor_m,
        help="how far (m) a suggested route may leave the original one "
        f"(default {SuggestSettings().corridor_m:g})",
    )
    parser.set_defaults(func=run)


def add_assessment_options(parser: argparse.ArgumentParser) -> None:
    """The map and the assumptions of an assessment (shared with ``assess-batch``)."""
    parser.add_argument(
        "--map",
        default="default",
        help="'default' (embedded Center City East map), 'philadelphia', or a .npz map bundle",
    )
    parser.add_argument(
        "--threshold",
        type=float,
        default=DEFAULTS.threshold,
        help=f"acceptable risk per flight (default {DEFAULTS.threshold:g})",
    )
    parser.add_argument(
        "--period-steps",
        type=int,
        default=DEFAULTS.period_steps,
        help=f"N, 100 Hz steps per risk step (default {DEFAULTS.period_steps})",
    )
    parser.add_argument(
        "--horizon",
        type=int,
        default=DEFAULTS.horizon,
        help=f"T, risk steps per CONOPS window (default {DEFAULTS.horizon})",
    )
    parser.add_argument(
        "--position-uncertainty",
        type=float,
        metavar="M",
        default=DEFAULTS.position_uncertainty_m,
        help="half-width (m) of the position box at each window start "
        f"(default {DEFAULTS.position_uncertainty_m:g})",
    )
    parser.add_argument(
        "--loss-rate",
        type=float,
        metavar="PER_H",
        default=DEFAULTS.loss_of_control_per_h,
        help="loss-of-control rate per flight hour with a hazard cause present "
        f"(default {DEFAULTS.loss_of_control_per_h:g})",
    )
    parser.add_argument(
        "--wind",
        type=float,
        nargs=2,
        metavar=("NORTH", "EAST"),
        default=PAPER_WIND,
        help="wind (m/s) assumed for the wind cause",
    )
    parser.add_argument(
        "--hazard-model",
        choices=HAZARD_MODELS,
        default=DEFAULTS.hazard_model,
        help="what each cause does: 'uniform' (the paper's) or 'city' (GPS glitch, deficient "
        f"rotor with saturation, Dryden gusts; docs/engine.md) (default {DEFAULTS.hazard_model})",
    )
    parser.add_argument(
        "--cruise-speed",
        type=float,
        default=DEFAULT_CRUISE_SPEED_M_S,
        help="speed (m/s) for WPL files, which do not carry one",
    )
    parser.add_argument(
        "--no-gains", action="store_true", help="skip the PRR-offline gain solves (assessment only)"
    )


def assessment_config(args: argparse.Namespace) -> AssessmentConfig:
    """The :class:`AssessmentConfig` of the options :func:`add_assessment_options` added."""
    return AssessmentConfig(
        threshold=args.threshold,
        period_steps=args.period_steps,
        horizon=args.horizon,
        position_uncertainty_m=args.position_uncertainty,
        loss_of_control_per_h=args.loss_rate,
        wind_m_s=(args.wind[0], args.wind[1]),
        hazard_model=args.hazard_model,
        solve_gains=not args.no_gains,
    )


def run(args: argparse.Namespace) -> int:
    try:
        config = assessment_config(args)
        outputs = (("--json", args.json), ("--plot", args.plot), ("--suggest", args.suggest))
        for flag, path in outputs:
            if path not in (None, "-"):
                check_output_file(path, flag)
        mission = load_mission(args.mission, cruise_speed_m_s=args.cruise_speed)
        named = geo_map(args.map)
        store = _open_store(args.db) if args.db else None
    except (MissionError, MapDataError, EngineError, ValueError, OSError) as error:
        return _error(error)
    out = sys.stderr if args.json == "-" else sys.stdout
    try:
        fence = (  # a .plan's geoFence section, if any
            plan_fence(Path(args.mission).read_text(encoding="utf-8"))
            if str(args.mission).endswith(".plan")
            else []
        )
        assessment = assess_mission(
            mission, named.maps, named.frame, config=config, map_name=named.name, fence=fence
        )
        _print_summary(assessment, out)
        _write_outputs(assessment, named, args, store)
    except (MissionError, EngineError, ValueError, OSError) as error:
        return _error(error)
    finally:
        if store is not None:
            store.dispose()
    if args.suggest:
        try:
            _suggest(mission, assessment, named, config, args, out)
        except (MissionError, EngineError, ValueError, OSError) as error:
            return _error(error, "--suggest: ")
    return EXIT_ACCEPT if assessment.verdict is Verdict.ACCEPT else EXIT_REJECT


def _open_store(url: str) -> Store:
    from prreach_gcs.store import create_store

    return create_store(url)


def _error(error: Exception, context: str = "") -> int:
    print(f"prreach-gcs assess: error: {context}{error}", file=sys.stderr)
    return EXIT_ERROR


def _suggest(
    mission: Mission,
    before: MissionAssessment,
    named: NamedMap,
    config: AssessmentConfig,
    args: argparse.Namespace,
    out: TextIO,
) -> None:
    """Search, write the best variant, and print its full assessment beside the original's."""
    from prreach_gcs.service.suggestion import suggest_mission  # SciPy's graphs, when asked

    settings = SuggestSettings(corridor_m=args.corridor)
    frame = named.frame
    if frame is None:  # geo_map refuses these already
        raise ValueError(f"map {named.name!r} has no geographic frame")
    suggestion = suggest_mission(mission, named.maps, frame, config, settings=settings)
    write_plan(suggestion.best.mission, args.suggest)
    after = assess_mission(
        suggestion.best.mission, named.maps, frame, config=config, map_name=named.name
    )
    print(f"suggestion ({args.suggest}, {len(suggestion.best.mission.items)} items):", file=out)
    _print_contributors(after.to_dict()["contributors"], out)
    print(f"  search (nominal gains): {suggestion.note()}", file=out)
    print(
        f"suggested route: risk {before.risk:.3e} -> {after.risk:.3e} "
        f"({after.scored_gains} gains), {suggestion.extra_distance_m:+.0f} m, "
        f"{suggestion.extra_time_s:+.0f} s: {after.verdict.value.upper()} "
        f"vs threshold {config.threshold:.3e}",
        file=out,
    )


def geo_map(spec: str) -> NamedMap:
    """The map ``spec`` names, which must have a geographic frame (missions are WGS84)."""
    named = load_map(spec)
    if named.frame is None:
        raise MapDataError(
            f"map {spec!r} is in map units without a geographic frame; a mission needs a map "
            "in metres with a home (e.g. --map default)"
        )
    return named


def _write_outputs(
    assessment: MissionAssessment, named: NamedMap, args: argparse.Namespace, store: Store | None
) -> None:
    if args.json:
        text = json.dumps(assessment.to_dict(), indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n", encoding="utf-8")
    if args.plot:
        from prreach_gcs.report.assessment import plot_assessment  # matplotlib only when asked

        outcome = assessment.config.primary_outcome
        plot_assessment(assessment, named.maps[outcome], args.plot, outcome=outcome)
    if store is not None:
        from prreach_gcs.service.records import save_assessment

        path = Path(args.mission)
        text = path.read_text(encoding="utf-8")
        saved = save_assessment(
            store, assessment, text, file_format=file_format(text), name=path.name
        )
        print(
            f"stored: mission {saved.mission.id}, assessment {saved.assessment.id}, "
            f"{len(saved.gain_sets)} gain sets"
        )


def _print_summary(assessment: MissionAssessment, out: TextIO) -> None:
    document = assessment.to_dict()
    assumptions = document["assumptions"]
    gains = assessment.scored_gains
    print(
        f"mission {document['mission_sha256'][:12]} on map {document['map']}: "
        f"{len(assessment.legs)} legs, {assumptions['windows']} windows of T = "
        f"{assumptions['window_horizon_T']} risk steps of N = "
        f"{assumptions['risk_period_steps_N']} x {assumptions['dt_s']} s",
        file=out,
    )
    causes = list(document["causes"][gains])
    outcomes = list(document["causes"][gains][causes[0]]["outcomes"])
    columns = [f"{c}/{o}" for c in causes for o in outcomes]
    print(
        f"{'leg':>4} {'item':>4} {'cmd':>4} {'time s':>8} " + " ".join(f"{c:>16}" for c in columns),
        file=out,
    )
    for leg in document["legs"]:
        risks = leg["risk"][gains]
        values = " ".join(f"{risks[c][o]:16.3e}" for c in causes for o in outcomes)
        print(
            f"{leg['index']:>4} {leg['item']:>4} {leg['command']:>4} "
            f"{leg['duration_s']:8.1f} {values}",
            file=out,
        )
    for cause in causes:
        entry = document["causes"][gains][cause]
        per_outcome = ", ".join(f"{o} {r:.3e}" for o, r in entry["outcomes"].items())
        nominal = document["causes"]["nominal"][cause]["success_probability"]
        print(
            f"{cause:>8}: success {entry['success_probability']:.6f} ({per_outcome}); "
            f"with nominal gains {nominal:.6f}",
            file=out,
        )
    for gain_set in document["gain_sets"]:
        status = "verified" if gain_set["verified"] else "NOT verified"
        print(
            f"  PRR-offline {gain_set['cause']}/{gain_set['outcome']}: {status}, risk "
            f"{gain_set['risk_nominal_gains']:.3e} -> {gain_set['risk']:.3e} "
            f"({gain_set['solve_time_s'] * 1e3:.0f} ms; {gain_set['message']})",
            file=out,
        )
    _print_contributors(document["contributors"], out)
    fence = fence_line(document["fence_breaches"])
    if fence is not None:
        print(fence, file=out)
    print(
        f"success probability {document['success_probability']:.6f}, risk "
        f"{document['risk']:.3e} vs threshold {document['threshold']:.3e} "
        f"({gains} gains): {document['verdict'].upper()}"
        + (f" ({document['reason']})" if document["reason"] else ""),
        file=out,
    )


def _print_contributors(contributors: dict, out: TextIO) -> None:
    """Where the risk comes from: shares by cause and outcome, then the top parts."""
    split = ", ".join(
        f"{name} {share:.1%}"
        for group in ("causes", "outcomes")
        for name, share in contributors[group].items()
    )
    print(f"where the risk comes from ({split}):", file=out)
    for kind in ("legs", "windows", "areas"):
        for entry in contributors[kind][:3]:
            print(f"  {entry['share']:6.1%} {entry['risk']:.2e}  {entry['label']}", file=out)

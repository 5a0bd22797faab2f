"""Results, tables and figures of the reproduction (see :mod:`prreach_gcs.experiments.reproduce`).

``results_json`` gives the issue's schema (plus the exact-integration figures beside the
surrogate's); ``tables_markdown`` lays them out as the paper's Tables I-III with the paper's
numbers beside ours; ``figure_offline`` and ``figure_online`` draw the paper's Figures 1 and 2.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.engine.optimize import GainEvaluation, evaluate_gain
from prreach_gcs.engine.reach import Conops, Footprints
from prreach_gcs.engine.risk import polygon_batch
from prreach_gcs.experiments.reproduce import CAUSES, OUTCOMES, Cell, Prepared, online_trial
from prreach_gcs.report.maps import draw_map, to_plot_xy

__all__ = [
    "PAPER_TABLE_I",
    "PAPER_TABLE_II",
    "PAPER_TABLE_III",
    "figure_offline",
    "figure_online",
    "results_json",
    "tables_markdown",
]

# The paper's numbers (Section VI), by cause then outcome.
PAPER_TABLE_I = {  # % risk reduction, % increased distance
    "rotor": {"person": (23.55, 598.90), "building": (1.62, 780.10)},
    "sensor": {"person": (8.10, 33.87), "building": (1.40, 89.50)},
    "wind": {"person": (25.52, 3.15), "building": (3.27, 0.31)},
}
PAPER_TABLE_II = {  # reduction offline, online; distance offline, online
    "rotor": {"person": (23.62, 47.84, 311.07, 42.70), "building": (3.98, 24.25, 417.17, 80.46)},
    "sensor": {"person": (8.46, 43.90, 37.87, -27.58), "building": (3.29, 25.03, 108.89, -16.77)},
    "wind": {"person": (24.02, 53.46, -4.05, -27.83), "building": (3.18, 29.39, 2.16, -37.19)},
}
PAPER_TABLE_III = {  # runtime mean, max, std (s)
    "rotor": {"person": (8.829, 11.457, 0.812), "building": (9.524, 11.070, 1.147)},
    "sensor": {"person": (7.994, 9.969, 1.031), "building": (9.424, 10.763, 0.965)},
    "wind": {"person": (53.630, 396.593, 68.337), "building": (16.899, 38.678, 10.774)},
}
REACH_ALPHA = 0.55


def _reduction(new: float, base: float) -> float:
    return 100.0 * (base - new) / base


def _increase(new: float, base: float) -> float:
    return 100.0 * (new - base) / base


def _offline_entry(cell: Cell) -> dict:
    lqr, prr = cell.offline.baseline, cell.offline.result
    return {
        "risk_reduction_pct": _mean_pct([(prr.risk, lqr.risk)], _reduction),
        "distance_increase_pct": _mean_pct([(prr.final_distance, lqr.final_distance)], _increase),
        "risk_reduction_exact_pct": _mean_pct([(prr.risk_exact, lqr.risk_exact)], _reduction),
        "lqr_risk": lqr.risk,
        "prr_risk": prr.risk,
        "lqr_risk_exact": lqr.risk_exact,
        "prr_risk_exact": prr.risk_exact,
        "lqr_final_distance": lqr.final_distance,
        "prr_final_distance": prr.final_distance,
        "verified": cell.offline.verified,
        "solve_time_s": cell.offline.solve_time_s,
    }


def _mean_pct(pairs: list[tuple[float, float]], pct) -> float | None:
    """Mean percentage over the trials whose baseline is positive (else undefined: None)."""
    values = [pct(new, base) for new, base in pairs if base > 0.0]
    return float(np.mean(values)) if values else None


def _online_entry(cell: Cell) -> dict:
    # A trial whose LQR risk-to-go is zero (e.g. a late onset off the map) has no defined %
    # reduction; it is left out of that mean and counted in trials_used.
    trials = cell.trials
    entry: dict = {
        "trials": len(trials),
        "trials_used": sum(t.lqr.risk > 0.0 for t in trials),
        "trials_used_exact": sum(t.lqr.risk_exact > 0.0 for t in trials),
    }
    for name in ("offline", "online"):
        for kind, attr in (("", "risk"), ("_exact", "risk_exact")):
            pairs = [(getattr(getattr(t, name), attr), getattr(t.lqr, attr)) for t in trials]
            entry[f"{name}_risk_reduction{kind}_pct"] = _mean_pct(pairs, _reduction)
        pairs = [(getattr(t, name).final_distance, t.lqr.final_distance) for t in trials]
        entry[f"{name}_distance_increase_pct"] = _mean_pct(pairs, _increase)
    for name in ("lqr", "offline", "online"):
        for kind, attr in (("", "risk"), ("_exact", "risk_exact")):
            entry[f"mean_{name}_risk_to_go{kind}"] = float(
                np.mean([getattr(getattr(t, name), attr) for t in trials])
            )
        entry[f"mean_{name}_final_distance"] = float(
            np.mean([getattr(t, name).final_distance for t in trials])
        )
    entry["online_verified_fraction"] = float(np.mean([t.online_verified for t in trials]))
    return entry


def _runtime_entry(cell: Cell) -> dict:
    times = np.array([t.online_solve_time_s for t in cell.trials])
    return {"mean": float(times.mean()), "max": float(times.max()), "std": float(times.std())}


def results_json(prep: Prepared, cells: Sequence[Cell]) -> dict:
    """One map's entry of ``results.json``."""
    sc = prep.scenario
    out: dict = {"offline": {}, "online": {}, "runtime_s": {}}
    for cell in cells:
        for key, entry in (
            ("offline", _offline_entry(cell)),
            ("online", _online_entry(cell)),
            ("runtime_s", _runtime_entry(cell)),
        ):
            out[key].setdefault(cell.cause.value, {})[cell.outcome] = entry
    out["settings"] = {
        "units": sc.named.units,
        "start_xy": list(sc.conops.start_xy),
        "initial_half_width": sc.conops.initial_half_width,
        "target_xy": list(sc.conops.target_xy),
        "horizon_T": sc.horizon,
        "risk_period_steps_N": sc.period_steps,
        "risk_period_s": sc.period_steps * 0.01,
        "lqr_Q_diag": np.diag(sc.Q).tolist(),
        "lqr_R_diag": np.diag(sc.R).tolist(),
        "decay_rate_s": sc.decay_rate_per_s,
        "surrogate_degree": sc.degree,
        "fit_domain": list(prep.domain),
        "surrogate_fit": {outcome: fit.to_dict() for outcome, fit in prep.fits.items()},
        "map_sha256": {k: m.content_hash() for k, m in sc.named.maps.items()},
    }
    return out


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def tables_markdown(results: dict) -> str:
    """The paper's Tables I-III for each map, ours beside the paper's."""
    lines = ["# Reproduction of PRReach, Tables I-III", ""]
    lines += [
        "Ours | paper in every cell.  Risks are the surrogate's (what the paper reports); the "
        "exact-integration figures are beside them.  Settings per map at the end of each "
        "section and in `results.json`.",
        "",
    ]
    for map_name, res in results.items():
        lines += _table_i(map_name, res) + _table_ii(map_name, res) + _table_iii(map_name, res)
        settings = res["settings"]
        lines += [
            f"Settings ({map_name}): T = {settings['horizon_T']} risk steps of "
            f"N = {settings['risk_period_steps_N']} model steps ({settings['risk_period_s']:g} s), "
            f"surrogate degree {settings['surrogate_degree']} (fit R² person "
            f"{settings['surrogate_fit']['person']['r2']:.2f}, building "
            f"{settings['surrogate_fit']['building']['r2']:.2f} over the fit domain).",
            "",
        ]
    return "\n".join(lines)


def _table_i(map_name: str, res: dict) -> list[str]:
    rows = [
        f"## {map_name}: Table I, PRR-offline against LQR",
        "",
        "| cause | % risk red. person | % risk red. building | % dist. incr. person | "
        "% dist. incr. building | LQR / PRR risk person (surrogate; exact) | "
        "LQR / PRR risk building (surrogate; exact) | final distance LQR / PRR person; building |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for cause in CAUSES:
        c = res["offline"][cause.value]
        paper = PAPER_TABLE_I[cause.value]
        risks = [
            f"{c[o]['lqr_risk']:.4g} / {c[o]['prr_risk']:.4g}; "
            f"{c[o]['lqr_risk_exact']:.4g} / {c[o]['prr_risk_exact']:.4g}"
            for o in OUTCOMES
        ]
        rows.append(
            f"| {cause.value} | "
            + " | ".join(f"{_fmt(c[o]['risk_reduction_pct'])} \\| {paper[o][0]}" for o in OUTCOMES)
            + " | "
            + " | ".join(
                f"{_fmt(c[o]['distance_increase_pct'])} \\| {paper[o][1]}" for o in OUTCOMES
            )
            + f" | {risks[0]} | {risks[1]} | "
            + "; ".join(
                f"{c[o]['lqr_final_distance']:.3g} / {c[o]['prr_final_distance']:.3g}"
                for o in OUTCOMES
            )
            + " |"
        )
    return [*rows, ""]


def _table_ii(map_name: str, res: dict) -> list[str]:
    rows = [
        f"## {map_name}: Table II, PRR-offline and PRR-online against LQR from the onset",
        "",
        "| cause | outcome | % risk red. offline | % risk red. online | % dist. incr. offline | "
        "% dist. incr. online | exact % risk red. offline / online | "
        "mean final distance LQR / offline / online | online verified |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cause in CAUSES:
        for outcome in OUTCOMES:
            c = res["online"][cause.value][outcome]
            p = PAPER_TABLE_II[cause.value][outcome]
            rows.append(
                f"| {cause.value} | {outcome} | "
                f"{_fmt(c['offline_risk_reduction_pct'])} \\| {p[0]} | "
                f"{_fmt(c['online_risk_reduction_pct'])} \\| {p[1]} | "
                f"{_fmt(c['offline_distance_increase_pct'])} \\| {p[2]} | "
                f"{_fmt(c['online_distance_increase_pct'])} \\| {p[3]} | "
                f"{_fmt(c['offline_risk_reduction_exact_pct'])} / "
                f"{_fmt(c['online_risk_reduction_exact_pct'])} | "
                f"{c['mean_lqr_final_distance']:.3g} / {c['mean_offline_final_distance']:.3g} / "
                f"{c['mean_online_final_distance']:.3g} | "
                f"{100 * c['online_verified_fraction']:.0f} % of {c['trials']} |"
            )
    return [*rows, ""]


def _table_iii(map_name: str, res: dict) -> list[str]:
    rows = [
        f"## {map_name}: Table III, PRR-online solve time (s)",
        "",
        "| cause | person mean | person max | person std | building mean | building max | "
        "building std |",
        "|---|---|---|---|---|---|---|",
    ]
    for cause in CAUSES:
        cells = []
        for outcome in OUTCOMES:
            t = res["runtime_s"][cause.value][outcome]
            p = PAPER_TABLE_III[cause.value][outcome]
            cells += [f"{t[k]:.3f} \\| {v}" for k, v in zip(("mean", "max", "std"), p, strict=True)]
        rows.append(f"| {cause.value} | " + " | ".join(cells) + " |")
    return [*rows, ""]


# -- figures ------------------------------------------------------------------------------


def _view(prep: Prepared, drawn: Sequence[Footprints]):
    """The map's extent and every drawn reach set, with a 5 % margin (the paper's CONOPS
    starts and ends off its map, the city's sensor-error flights leave the data window)."""
    points = [polygon_batch(fp.centers, fp.generators).vertices.reshape(-1, 2) for fp in drawn]
    xmin, xmax, ymin, ymax = prep.scenario.named.extent
    points.append(np.array([[xmin, ymin], [xmax, ymax]]))
    low, high = np.vstack(points).min(axis=0), np.vstack(points).max(axis=0)
    pad = 0.05 * (high - low).max()
    return (low[0] - pad, high[0] + pad, low[1] - pad, high[1] + pad)


def _draw_reach(ax, fp: Footprints, first: int, colour: str, label: str, ned: bool) -> None:
    """Reach-set outlines every other risk step (and the last), and the centre trajectory."""
    vertices = polygon_batch(fp.centers, fp.generators).vertices
    for k in sorted({*range(first, len(vertices), 2), len(vertices) - 1}):
        polygon = to_plot_xy(np.vstack([vertices[k], vertices[k][:1]]), ned)
        ax.plot(polygon[:, 0], polygon[:, 1], color=colour, alpha=REACH_ALPHA, lw=0.8)
    path = to_plot_xy(fp.centers[first:], ned)
    ax.plot(path[:, 0], path[:, 1], "-o", color=colour, ms=2.5, lw=1.8, label=label)


def _nominal(prep: Prepared, cause: Cause, outcome: str, conops: Conops) -> GainEvaluation:
    case = prep.base_cases[cause]
    calm = Conops(
        conops.initial_set,
        conops.horizon,
        conops.period_steps,
        conops.reference_xy,
        conops.target_xy,
    )
    return evaluate_gain(case.nominal_model, calm, case.K_nominal, prep.surrogates[outcome])


def _colour_label(prep: Prepared, outcome: str) -> str:
    if prep.scenario.named.frame is None:
        return f"{outcome} density as given (normalised, no unit)"
    return f"q x λ {outcome}: P({outcome}) per risk step"


def _finish(ax, prep: Prepared, title: str) -> None:
    ned = prep.scenario.named.frame is not None
    target = to_plot_xy(np.asarray(prep.scenario.conops.target_xy), ned)
    ax.plot(*target, marker="X", color="red", ms=11, ls="none", label="target")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", fontsize=7)


def figure_offline(prep: Prepared, path: str, outcome: str = "person") -> None:
    """Figure 1: per cause, nominal, LQR and PRR-offline trajectories with their reach sets."""
    sc = prep.scenario
    ned = sc.named.frame is not None
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.8), constrained_layout=True)
    nominals = {c: _nominal(prep, c, outcome, prep.base_cases[c].conops) for c in CAUSES}
    drawn = [
        fp
        for c in CAUSES
        for fp in (
            prep.offline[c, outcome].baseline.footprints,
            prep.offline[c, outcome].result.footprints,
            nominals[c].footprints,
        )
    ]
    view = _view(prep, drawn)
    for ax, cause in zip(axes, CAUSES, strict=True):
        solution = prep.offline[cause, outcome]
        image = draw_map(ax, sc.named.maps[outcome], view, ned=ned, units=sc.named.units)
        calm_path = to_plot_xy(nominals[cause].footprints.centers, ned)
        ax.plot(
            calm_path[:, 0],
            calm_path[:, 1],
            "--",
            color="0.45",
            lw=1.2,
            label="nominal LQR, no hazard",
        )
        _draw_reach(
            ax, solution.baseline.footprints, 0, "tab:blue", f"LQR under {cause.value}", ned
        )
        _draw_reach(ax, solution.result.footprints, 0, "tab:orange", "PRR-offline", ned)
        _finish(
            ax,
            prep,
            f"{cause.value}: risk LQR {solution.baseline.risk:.3g} -> "
            f"PRR {solution.result.risk:.3g}\n(exact {solution.baseline.risk_exact:.3g} -> "
            f"{solution.result.risk_exact:.3g})",
        )
    fig.colorbar(image, ax=axes, shrink=0.8, label=_colour_label(prep, outcome))
    fig.suptitle(
        f"{sc.name}: PRR-offline against LQR, {outcome} map, reach sets outlined", fontsize=11
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figure_online(prep: Prepared, path: str, onset: int = 5, outcome: str = "building") -> None:
    """Figure 2: wind from step ``onset``; LQR, PRR-offline and PRR-online from there."""
    sc = prep.scenario
    ned = sc.named.frame is not None
    cause = Cause.WIND
    case = prep.base_cases[cause]
    trial = online_trial(
        sc,
        case,
        prep.offline[cause, outcome].K,
        prep.surrogates[outcome],
        sc.named.maps[outcome],
        onset,
    )
    fig, ax = plt.subplots(figsize=(8.5, 7.5), constrained_layout=True)
    nominal = _nominal(prep, cause, outcome, case.conops).footprints
    drawn = [nominal, trial.lqr.footprints, trial.offline.footprints, trial.online.footprints]
    image = draw_map(ax, sc.named.maps[outcome], _view(prep, drawn), ned=ned, units=sc.named.units)
    before = to_plot_xy(nominal.centers[: onset + 1], ned)
    ax.plot(
        before[:, 0], before[:, 1], "--", color="0.45", lw=1.5, label=f"nominal until k = {onset}"
    )
    for evaluation, colour, label in (
        (trial.lqr, "tab:blue", "LQR"),
        (trial.offline, "tab:orange", "PRR-offline"),
        (trial.online, "tab:green", "PRR-online"),
    ):
        _draw_reach(
            ax,
            evaluation.footprints,
            0,
            colour,
            f"{label}: risk-to-go {evaluation.risk:.3g} (exact {evaluation.risk_exact:.3g})",
            ned,
        )
    fig.colorbar(image, ax=ax, shrink=0.8, label=_colour_label(prep, outcome))
    _finish(ax, prep, f"{sc.name}: wind from k = {onset}, {outcome} map, reach sets outlined")
    fig.savefig(path, dpi=100)
    plt.close(fig)

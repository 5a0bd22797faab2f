"""Fit errors and heatmaps of the named hazard maps, for ``docs/maps.md``.

For each map and outcome and each degree: the surrogate's R^2, max and mean absolute error
against the exact map on the fit samples (the engine's FitReport), and the error of the mean
``lambda`` over random square footprints, surrogate integral against the exact (clipped)
integral.  Prints a markdown table and writes ``docs/figures/map_<name>.png`` (exact map and
degree-3 surrogate per outcome).

    python scripts/map_report.py [--maps paper philadelphia default] [--degrees 2 3 5 8]
"""

from __future__ import annotations

import argparse
import itertools
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from prreach_gcs.engine.hazard import GridMap, HazardMap
from prreach_gcs.engine.surrogate import PolynomialSurrogate
from prreach_gcs.maps import NamedMap, fit_cached, load_map
from prreach_gcs.report.maps import draw_map, to_plot_xy
from prreach_gcs.scenarios import PAPER_CONOPS, PHILADELPHIA_CONOPS

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
# The paper's CONOPS starts and ends off its map, so its surrogate must also be fitted over a
# domain that covers the flight (where the map is zero); real maps contain their CONOPS.
PAPER_FLIGHT_DOMAIN = (-0.5, 7.5, -0.5, 7.5)
COLOURBAR = {
    ("paper", "person"): "population density as given (normalised, no unit)",
    ("paper", "building"): "building density as given (normalised, no unit)",
    "person": "λ person = P(hit a person | down here)",
    "building": "λ building = covered fraction",
}


def footprint_errors(
    hazard_map: HazardMap, surrogate: PolynomialSurrogate, extent, rng: np.random.Generator
) -> tuple[float, float]:
    """Mean and max abs error of the mean lambda over 200 random squares of 1/8 map width."""
    xmin, xmax, ymin, ymax = extent
    side = min(xmax - xmin, ymax - ymin) / 8
    corners = np.column_stack(
        [rng.uniform(xmin, xmax - side, 200), rng.uniform(ymin, ymax - side, 200)]
    )
    square = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    polygons = corners[:, None, :] + square[None, :, :]
    exact = np.array([hazard_map.integrate_polygon(p) for p in polygons]) / side**2
    approx = surrogate.integrate_polygons(polygons, polygons[:, 0, :]) / side**2
    error = np.abs(approx - exact)
    return float(error.mean()), float(error.max())


def fit_domains(named: NamedMap) -> list:
    return [named.extent] if named.frame is not None else [named.extent, PAPER_FLIGHT_DOMAIN]


def fit_rows(named: NamedMap, degrees: list[int]) -> list[str]:
    rows = []
    rng = np.random.default_rng(3)
    for outcome, hazard_map in named.maps.items():
        for domain, degree in itertools.product(fit_domains(named), degrees):
            surrogate, report = fit_cached(hazard_map, degree=degree, domain=domain)
            mean_fp, max_fp = footprint_errors(hazard_map, surrogate, domain, rng)
            where = "map" if domain == named.extent else "flight"
            rows.append(
                f"| {named.name} | {outcome} | {where} | {degree} | {report.r2:.3f} | "
                f"{report.max_abs_error:.3g} | {report.mean_abs_error:.3g} | "
                f"{report.max_value:.3g} | {mean_fp:.3g} | {max_fp:.3g} |"
            )
    return rows


def _conops_overlay(ax, named: NamedMap) -> None:
    if named.frame is None:
        conops_list = [PAPER_CONOPS]
    else:
        conops_list = [c.local(named.frame) for c in PHILADELPHIA_CONOPS]
    ned = named.frame is not None
    for index, conops in enumerate(conops_list):
        h = conops.initial_half_width
        cx, cy = conops.start_xy
        square = np.array([[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h]])
        square = to_plot_xy(np.vstack([square, square[:1]]), ned)
        target = to_plot_xy(np.array(conops.target_xy), ned)
        start = to_plot_xy(np.array(conops.start_xy), ned)
        ax.plot(square[:, 0], square[:, 1], color="tab:cyan", lw=1.2)
        ax.annotate(
            "",
            xy=target,
            xytext=start,
            arrowprops={"arrowstyle": "->", "color": "tab:cyan", "lw": 1.0},
        )
        ax.text(*start, f" {index + 1}" if ned else " X0", color="tab:cyan", fontsize=8)
    ax.plot(*target, marker="x", color="red", ms=9, mew=2, ls="none", label="target")
    ax.legend(loc="upper left", fontsize=7)


def figure(named: NamedMap, path: Path) -> None:
    ned = named.frame is not None
    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5), constrained_layout=True)
    view = fit_domains(named)[-1]  # the paper's flight domain shows its off-map CONOPS
    for row, (outcome, hazard_map) in enumerate(named.maps.items()):
        surrogate, report = fit_cached(hazard_map, degree=3, domain=view)
        image = draw_map(axes[row, 0], hazard_map, view, ned=ned, units=named.units)
        vmax = float(np.max(image.get_array()))
        label = COLOURBAR.get((named.name, outcome), COLOURBAR[outcome])
        fig.colorbar(image, ax=axes[row, 0], label=label, shrink=0.85)
        axes[row, 0].set_title(f"{named.name}: {outcome}, exact map")
        _conops_overlay(axes[row, 0], named)
        fitted = GridMap(view, _sample(surrogate, view))
        image = draw_map(axes[row, 1], fitted, view, ned=ned, units=named.units)
        image.set_clim(0.0, vmax)
        fig.colorbar(image, ax=axes[row, 1], label=label, shrink=0.85)
        axes[row, 1].set_title(f"degree-3 surrogate, R² = {report.r2:.2f} (clipped at 0)")
    if ned:
        fig.suptitle(f"{named.description} (north up)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _sample(surrogate: PolynomialSurrogate, view, pixels: int = 300) -> np.ndarray:
    xmin, xmax, ymin, ymax = view
    xs = np.linspace(xmin, xmax, pixels, endpoint=False) + (xmax - xmin) / pixels / 2
    ys = np.linspace(ymin, ymax, pixels, endpoint=False) + (ymax - ymin) / pixels / 2
    points = np.stack(np.meshgrid(xs, ys), axis=-1)
    return np.clip(surrogate(points), 0.0, None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["paper", "philadelphia", "default"])
    parser.add_argument("--degrees", nargs="+", type=int, default=[2, 3, 5, 8])
    args = parser.parse_args()
    FIGURES.mkdir(parents=True, exist_ok=True)
    print(
        "| map | outcome | fit domain | degree | R² | max abs err | mean abs err | max λ |"
        " footprint mean err | footprint max err |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.maps:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # repairs of known OSM/LI geometry
            named = load_map(name)
        for row in fit_rows(named, args.degrees):
            print(row)
        figure(named, FIGURES / f"map_{name}.png")


if __name__ == "__main__":
    main()

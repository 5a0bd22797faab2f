"""Shared by the benchmarks: summary statistics of timings (run them from the project root)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def stats(samples_s: list[float]) -> dict:
    """Count, median, p95, max and mean of timings given in seconds, reported in ms."""
    a = np.asarray(samples_s) * 1000.0
    return {
        "n": int(a.size),
        "median_ms": float(np.median(a)),
        "p95_ms": float(np.percentile(a, 95)),
        "max_ms": float(a.max()),
        "mean_ms": float(a.mean()),
    }


def save_report(name: str, report: dict) -> Path:
    """Write ``report`` as ``bench/results/<name>.json``; returns the path."""
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / f"{name}.json"
    out.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return out

"""Shared fixtures for the engine tests: the paper's CONOPS on a synthetic or real grid (the
paper's own, embedded in the package)."""

from __future__ import annotations

import numpy as np
import pytest

from prreach_gcs.engine.hazard import GridMap
from prreach_gcs.engine.pipeline import shared_fit_domain
from prreach_gcs.engine.problem import build_case, position_box
from prreach_gcs.engine.surrogate import fit_surrogate
from prreach_gcs.maps.registry import load_map


@pytest.fixture(scope="session")
def paper_person_map() -> GridMap:
    return load_map("paper").maps["person"]


@pytest.fixture(scope="session")
def paper_cases():
    start = position_box(np.array([5.5, 6.0]), 1.0)
    return {c: build_case(c, start, np.zeros(2)) for c in ("rotor", "sensor", "wind")}


@pytest.fixture(scope="session")
def paper_surrogate(paper_person_map, paper_cases):
    domain = shared_fit_domain(list(paper_cases.values()))
    return fit_surrogate(paper_person_map, 3, domain=domain)[0]

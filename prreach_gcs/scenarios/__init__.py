"""Scenarios: the CONOPS the product flies and the model settings that go with them.

The paper's CONOPS (Section V-C) and the Center City East, Philadelphia ones, with the LQR
weights, risk period and margins each is solved with.  ``solve``, the reproduction and the
benchmarks all take their scenarios from here.
"""

from prreach_gcs.scenarios.conops import (
    PAPER_CONOPS,
    PHILADELPHIA_CONOPS,
    ConopsSpec,
    GeoConops,
    philadelphia_conops,
)

__all__ = ["PAPER_CONOPS", "PHILADELPHIA_CONOPS", "ConopsSpec", "GeoConops", "philadelphia_conops"]

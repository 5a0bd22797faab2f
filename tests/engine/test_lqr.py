"""The LQR baseline agrees with python-control's ``dlqr`` (which the engine no longer imports)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from prreach_gcs.engine.dynamics import (
    LQR_Q,
    LQR_R,
    Cause,
    discrete_model,
    lqr_gain,
    spectral_radius,
)


@pytest.mark.parametrize("cause", list(Cause))
def test_lqr_gain_is_python_controls_dlqr(cause):
    model = discrete_model(cause)
    K = lqr_gain(model)
    expected, _, _ = control.dlqr(model.A, model.B, LQR_Q, LQR_R)
    np.testing.assert_allclose(K, expected, rtol=1e-12, atol=1e-12)
    assert spectral_radius(model.A - model.B @ K) < 1.0

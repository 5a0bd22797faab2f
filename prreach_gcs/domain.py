"""The product's shared vocabulary: hazard causes, outcomes, verdicts, gain-set statuses and the
two numbers every layer agrees on (the model step and the gain shape).

One definition each, with no dependencies, so that the engine, the link, the store, the
simulator and the command line (whose ``--help`` must not load numpy) all use the same names.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Literal

__all__ = [
    "DEFAULT_HAZARD_MODEL",
    "GAIN_SHAPE",
    "HAZARD_CAUSES",
    "HAZARD_MODELS",
    "LOSS_OF_CONTROL_PER_H",
    "MODEL_DT_S",
    "OUTCOMES",
    "Cause",
    "GainStatus",
    "HazardModelName",
    "Outcome",
    "Verdict",
    "loss_of_control_per_step",
]

# The linearised quadrotor is discretised at 100 Hz (zero-order hold); the simulator steps at
# the same rate and risk periods are whole numbers of these steps.
MODEL_DT_S = 0.01
# u = -K (x - x_ref): 4 inputs (thrust, three torques) by 12 states.
GAIN_SHAPE = (4, 12)
# Per-step outcome probability on real maps: P(loss of control in the step) x lambda, the
# ground-risk construction of JARUS SORA and of the service's assessment (whose default rate
# this is).  Without it the paper's product over 25 steps of a city's lambda
# (person ~0.07, building ~0.42) is ~0.8 and ~1 whatever the gains, and nothing can be
# compared.  The constraints p_k <= r_k are unchanged by the factor.
LOSS_OF_CONTROL_PER_H = 0.01


def loss_of_control_per_step(period_s: float, per_h: float = LOSS_OF_CONTROL_PER_H) -> float:
    """``q``: probability of losing control within a risk period of ``period_s`` seconds."""
    return -math.expm1(-per_h / 3600.0 * period_s)


class Cause(StrEnum):
    """Hazard causes of the paper, plus the nominal case."""

    NONE = "none"
    ROTOR = "rotor"
    SENSOR = "sensor"
    WIND = "wind"


HAZARD_CAUSES = (Cause.ROTOR, Cause.SENSOR, Cause.WIND)

# What each cause does (engine.cause_models): "uniform" is the paper's model, "city" the one
# derived from PX4's estimator and airframe defaults and MIL-F-8785C's gusts.
HazardModelName = Literal["uniform", "city"]
HAZARD_MODELS: tuple[HazardModelName, ...] = ("uniform", "city")
# What the service assesses and flies, and so what the simulator flies unless told otherwise;
# the paper's reproduction keeps "uniform".
DEFAULT_HAZARD_MODEL: HazardModelName = "city"


class Outcome(StrEnum):
    """What a loss of control may hit: each outcome has its own hazard map (lambda)."""

    PERSON = "person"
    BUILDING = "building"


OUTCOMES = (Outcome.PERSON, Outcome.BUILDING)


class Verdict(StrEnum):
    ACCEPT = "accept"  # risk within threshold
    REJECT = "reject"


class GainStatus(StrEnum):
    """Where a gain set is: computed, on its way, and how the vehicle answered its upload."""

    COMPUTED = "computed"
    UPLOADED = "uploaded"
    VERIFIED = "verified"  # read back and active on the vehicle under the new id
    REFUSED = "refused"  # the vehicle rejected the commit; its old set stays active
    FAILED = "failed"  # the link failed before a commit could be confirmed

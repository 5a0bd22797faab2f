"""The product's shared vocabulary: hazard causes, outcomes, verdicts, gain-set statuses and the
two numbers every layer agrees on (the model step and the gain shape).

One definition each, with no dependencies, so that the engine, the link, the store, the
simulator and the command line (whose ``--help`` must not load numpy) all use the same names.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = [
    "GAIN_SHAPE",
    "HAZARD_CAUSES",
    "MODEL_DT_S",
    "OUTCOMES",
    "Cause",
    "GainStatus",
    "Outcome",
    "Verdict",
]

# The linearised quadrotor is discretised at 100 Hz (zero-order hold); the simulator steps at
# the same rate and risk periods are whole numbers of these steps.
MODEL_DT_S = 0.01
# u = -K (x - x_ref): 4 inputs (thrust, three torques) by 12 states.
GAIN_SHAPE = (4, 12)


class Cause(StrEnum):
    """Hazard causes of the paper, plus the nominal case."""

    NONE = "none"
    ROTOR = "rotor"
    SENSOR = "sensor"
    WIND = "wind"


HAZARD_CAUSES = (Cause.ROTOR, Cause.SENSOR, Cause.WIND)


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

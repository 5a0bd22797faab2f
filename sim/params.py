"""The simulator's parameter table: PX4 names, types and defaults, plus the PRR gain set.

Values are stored decoded (ints for INT32, floats for REAL32); the link layer encodes them
bytewise on the wire as PX4 does.  Each parameter may carry an accepted range: a write outside
it, or a non-finite REAL32 (other than a staged gain), is refused by echoing the old value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from prreach_gcs.link import ParamType, gain_param_name

__all__ = ["GAIN_NAMES", "ParamDef", "ParamStore", "default_params"]

GAIN_NAMES = tuple(gain_param_name(r, c) for r in range(4) for c in range(12))


@dataclass(frozen=True)
class ParamDef:
    name: str
    param_type: ParamType
    default: float | int
    low: float = -math.inf
    high: float = math.inf


def _r(name: str, default: float, low: float = -math.inf, high: float = math.inf) -> ParamDef:
    return ParamDef(name, ParamType.REAL32, float(default), low, high)


def _i(name: str, default: int, low: float = -math.inf, high: float = math.inf) -> ParamDef:
    return ParamDef(name, ParamType.INT32, int(default), low, high)


def default_params(sysid: int, gust_steps: int) -> list[ParamDef]:
    """Every parameter the vehicle exposes, in PARAM_REQUEST_LIST index order."""
    return [
        _i("MAV_SYS_ID", sysid, 1, 250),
        _r("MIS_TAKEOFF_ALT", 2.5, 0.5, 500.0),
        _r("MPC_XY_CRUISE", 5.0, 0.5, 20.0),
        _r("MPC_TKO_SPEED", 1.5, 0.1, 5.0),
        _r("MPC_Z_VEL_MAX_DN", 1.5, 0.1, 5.0),
        _r("MPC_LAND_SPEED", 0.7, 0.1, 3.0),
        _r("MPC_LAND_ALT1", 10.0, 0.0, 100.0),
        _r("NAV_ACC_RAD", 10.0, 0.05, 200.0),
        _r("NAV_MC_ALT_RAD", 0.8, 0.05, 10.0),
        _r("RTL_RETURN_ALT", 60.0, 0.0, 500.0),
        _r("COM_DISARM_LAND", 2.0, -1.0, 20.0),
        _i("SYS_FAILURE_EN", 0, 0, 1),
        _r("SIH_WIND_N", 0.0, -30.0, 30.0),
        _r("SIH_WIND_E", 0.0, -30.0, 30.0),
        _i("COM_ARM_AUTH_REQ", 0, 0, 1),
        _i("COM_ARM_AUTH_ID", 10, 0, 255),
        _i("COM_ARM_AUTH_MET", 0, 0, 1),
        _r("COM_ARM_AUTH_TO", 1.0, 0.1, 10.0),
        _r("MIS_DIST_1WP", 900.0, 0.0, 100_000.0),
        _r("MIS_DIST_WPS", 900.0, 0.0, 100_000.0),
        _i("MIS_TKO_LAND_REQ", 0, 0, 4),
        _i("GF_ACTION", 2, 0, 5),
        _r("GF_MAX_HOR_DIST", 0.0, 0.0, 10_000.0),
        _r("GF_MAX_VER_DIST", 0.0, 0.0, 10_000.0),
        _r("BAT1_CAPACITY", 5000.0, 1.0, 100_000.0),
        _i("BAT1_N_CELLS", 4, 1, 14),
        _r("BAT1_V_CHARGED", 4.05, 3.0, 4.5),
        _r("BAT1_V_EMPTY", 3.6, 2.5, 4.0),
        _r("BAT1_R_INTERNAL", 0.005, 0.0, 0.2),
        _r("BAT_LOW_THR", 0.15, 0.12, 0.5),
        _r("BAT_CRIT_THR", 0.07, 0.05, 0.5),
        _r("BAT_EMERGEN_THR", 0.05, 0.03, 0.5),
        _i("COM_LOW_BAT_ACT", 0, 0, 3),
        _r("COM_OF_LOSS_T", 1.0, 0.0, 60.0),
        _i("COM_OBL_RC_ACT", 0, 0, 7),
        _r("COM_RC_LOSS_T", 0.5, 0.0, 35.0),
        _i("NAV_RCL_ACT", 2, 0, 3),
        _r("MPC_VEL_MANUAL", 10.0, 1.0, 20.0),
        _r("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0),
        _r("MPC_HOLD_DZ", 0.1, 0.0, 1.0),
        _r("MC_ORBIT_RAD_MAX", 1000.0, 1.0, 10_000.0),
        _r("PRR_BAT_HOVER_A", 10.0, 0.1, 200.0),
        _i("PRR_GUST_STEPS", gust_steps, 1, 100_000),
        _i("PRR_GAIN_ID", 0),
        *(_r(name, 0.0) for name in GAIN_NAMES),
    ]


class ParamStore:
    """Named, typed, range-checked parameter values with stable indices."""

    def __init__(self, definitions: list[ParamDef]) -> None:
        self._defs = {d.name: d for d in definitions}
        self._order = [d.name for d in definitions]
        self._values: dict[str, float | int] = {d.name: d.default for d in definitions}

    def __contains__(self, name: str) -> bool:
        return name in self._defs

    def __getitem__(self, name: str) -> float | int:
        return self._values[name]

    def __len__(self) -> int:
        return len(self._order)

    def definition(self, name: str) -> ParamDef:
        return self._defs[name]

    def name_at(self, index: int) -> str | None:
        return self._order[index] if 0 <= index < len(self._order) else None

    def index_of(self, name: str) -> int:
        return self._order.index(name)

    def names(self) -> list[str]:
        return list(self._order)

    def put(self, name: str, value: float | int) -> None:
        """Set without checks (the vehicle's own writes)."""
        definition = self._defs[name]
        self._values[name] = (
            int(value) if definition.param_type is ParamType.INT32 else float(value)
        )

    def accepts(self, name: str, value: float | int) -> bool:
        """Whether a ground write of ``value`` is in range (NaN only for staged gains)."""
        definition = self._defs[name]
        if name in GAIN_NAMES:
            return True
        if isinstance(value, float) and not math.isfinite(value):
            return False
        return definition.low <= value <= definition.high

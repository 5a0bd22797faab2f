"""The vehicle's MAVLink side: PX4-style commands, parameters, gains, failures and telemetry.

:class:`Autopilot` owns the simulated vehicle (:mod:`sim.vehicle`), its navigator
(:mod:`sim.flight`), the mission server and the links.  It is driven by :mod:`sim.runner`:
``step()`` once per 10 ms of simulated time and ``handle()`` for every received message.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from prreach_gcs.engine.dynamics import Cause
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import (
    GAIN_ID_PARAM,
    MavlinkEndpoint,
    Message,
    MissionItem,
    decode_param_value,
    encode_param_value,
    gain_param_name,
    px4_accepts_unsigned,
)
from prreach_gcs.link.ids import HOME_RELATIVE_FRAMES, TERRAIN_FRAMES
from sim.arm_auth import ArmAuthorizer, AuthDecision
from sim.constants import (
    ALL_SENSORS,
    ARM_FORCE_MAGIC,
    FAILURE_TYPE_OK,
    FAILURE_UNIT_GPS,
    FAILURE_UNIT_MOTOR,
    MAV_MODE_FLAG_AUTO_ENABLED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_STABILIZE_ENABLED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
    MAV_STATE_ACTIVE,
    MAV_STATE_STANDBY,
    AutoMode,
    Cmd,
    Frame,
    MainMode,
    Result,
    Sensor,
)
from sim.flight import FlightMode, Navigator, NavItem
from sim.mission_server import MissionServer
from sim.params import GAIN_NAMES, ParamStore, default_params
from sim.telemetry import API_RATES_HZ, BUILDERS, GCS_RATES_HZ, STREAMABLE, Streams
from sim.vehicle import DT_S, Vehicle

__all__ = ["Autopilot", "Port"]

log = logging.getLogger("sim")

_MODE_BITS = {
    FlightMode.HOLD: AutoMode.LOITER,
    FlightMode.TAKEOFF: AutoMode.TAKEOFF,
    FlightMode.MISSION: AutoMode.MISSION,
    FlightMode.RTL: AutoMode.RTL,
    FlightMode.LAND: AutoMode.LAND,
}
_SUB_TO_MODE = {sub: mode for mode, sub in _MODE_BITS.items()}
# The simulated ground is flat at home's altitude, so above ground level (terrain frames) and
# above home are the same height here; a real terrain model would tell them apart.
_RELATIVE_FRAMES = HOME_RELATIVE_FRAMES | TERRAIN_FRAMES


@dataclass
class Port:
    """One MAVLink link of the vehicle and its stream table."""

    name: str
    endpoint: MavlinkEndpoint
    streams: Streams
    require_signed: bool = False
    rejected_unsigned: int = 0
    refused_names: set[str] = field(default_factory=set)

    def send(self, name: str, **fields: Any) -> None:
        self.endpoint.send(name, **fields)


@dataclass(frozen=True)
class _Command:
    """COMMAND_LONG or COMMAND_INT, normalised (``params[4:6]`` in degrees for COMMAND_INT)."""

    command: int
    params: tuple[float, ...]
    sender: tuple[int, int]
    port: Port


def _finite_int(value: float) -> int | None:
    return int(value) if math.isfinite(value) else None


class Autopilot:
    """A PX4-like autopilot around the simulated vehicle.

    Parameters
    ----------
    instance
        SITL instance number (system id ``1 + instance``).
    home
        Home position; the local NED frame is centred there.
    rng
        Random generator for gusts.
    gust_steps
        Default for ``PRR_GUST_STEPS``.
    wall_clock
        Monotonic clock for link-level timeouts (mission re-requests).
    """

    def __init__(
        self,
        *,
        instance: int,
        home: LocalFrame,
        rng: np.random.Generator,
        gust_steps: int,
        wall_clock: Callable[[], float],
    ) -> None:
        self.sysid = 1 + instance
        self.compid = 1
        self.frame = home
        self.t_s = 0.0
        self.params = ParamStore(default_params(self.sysid, gust_steps))
        self.vehicle = Vehicle(rng, gust_steps)
        self.nav = Navigator(self.vehicle, self.params, self._on_reached, self.statustext)
        self.missions = MissionServer(self._on_mission, clock=wall_clock)
        self.ports: list[Port] = []
        self.failures: dict[int, int] = {}
        self._staged: dict[str, float] = {}
        self._auth = ArmAuthorizer()
        self._pending_arm: list[_Command] = []
        self._global_at: tuple[float, tuple[int, int, float]] | None = None
        self._write_active_gains()

    def add_port(self, name: str, endpoint: MavlinkEndpoint, *, api: bool) -> Port:
        port = Port(
            name, endpoint, Streams(API_RATES_HZ if api else GCS_RATES_HZ), endpoint.signing
        )
        self.ports.append(port)
        return port

    # -- state read by telemetry --------------------------------------------------------
    def time_boot_ms(self) -> int:
        return int(self.t_s * 1000) & 0xFFFFFFFF

    def time_usec(self) -> int:
        return int(self.t_s * 1e6)

    def global_position(self) -> tuple[int, int, float]:
        """Latitude and longitude (1e-7 degrees) and altitude AMSL (m), once per step."""
        if self._global_at is None or self._global_at[0] != self.t_s:
            lat, lon, alt = self.frame.to_wgs84(*self.vehicle.x[:3])
            position = (int(np.rint(lat * 1e7)), int(np.rint(lon * 1e7)), float(alt))
            self._global_at = (self.t_s, position)
        return self._global_at[1]

    def mode_bits(self) -> tuple[int, int]:
        base = (
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MAV_MODE_FLAG_AUTO_ENABLED
            | MAV_MODE_FLAG_GUIDED_ENABLED
            | MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        if self.nav.armed:
            base |= MAV_MODE_FLAG_SAFETY_ARMED
        custom = (int(_MODE_BITS[self.nav.mode]) << 24) | (int(MainMode.AUTO) << 16)
        return base, custom

    def system_status(self) -> int:
        return MAV_STATE_ACTIVE if self.nav.armed else MAV_STATE_STANDBY

    def gps_faulty(self) -> bool:
        return self.failures.get(FAILURE_UNIT_GPS, FAILURE_TYPE_OK) != FAILURE_TYPE_OK

    def motor_faulty(self) -> bool:
        return self.failures.get(FAILURE_UNIT_MOTOR, FAILURE_TYPE_OK) != FAILURE_TYPE_OK

    def sensor_health(self) -> int:
        health = ALL_SENSORS
        if self.motor_faulty():
            health &= ~Sensor.MOTOR_OUTPUTS
        if self.gps_faulty():
            health &= ~(Sensor.GPS | Sensor.PREARM_CHECK)
        return health

    def in_mission_mode(self) -> bool:
        return self.nav.mode is FlightMode.MISSION

    # -- the loop ------------------------------------------------------------------------
    def step(self) -> None:
        """One model step, then whatever telemetry is due."""
        self.t_s += DT_S
        self.nav.update(self.t_s)
        self._resolve_arm(self._auth.tick(self.t_s))
        for port in self.ports:
            for name in port.streams.due(self.t_s):
                port.send(name, **BUILDERS[name](self))

    def tick_links(self) -> None:
        """Link-level timers (wall clock): mission upload re-requests."""
        self.missions.tick()

    def statustext(self, severity: int, text: str) -> None:
        log.info("STATUSTEXT %d: %s", severity, text)
        for port in self.ports:
            port.send("STATUSTEXT", severity=severity, text=text[:50])

    def handle(self, port: Port, message: Message) -> None:
        """Dispatch one received message (anything malformed is logged, never raised)."""
        if not self._for_us(message) or self._refused_unsigned(port, message):
            return
        handler = getattr(self, f"_on_{message.name.lower()}", None)
        try:
            if handler is not None:
                handler(port, message)
            elif message.name.startswith("MISSION_"):
                self.missions.handle(message, port.send)
        except (KeyError, ValueError, TypeError, OverflowError) as error:
            log.warning(
                "ignored malformed %s from %d/%d: %r",
                message.name,
                message.sysid,
                message.compid,
                error,
            )

    def _for_us(self, message: Message) -> bool:
        target = message.get("target_system")
        return target is None or target in (0, self.sysid)

    def _refused_unsigned(self, port: Port, message: Message) -> bool:
        # As PX4 with signing required: only RADIO_STATUS, ADSB_VEHICLE and COLLISION pass
        # unsigned; parameter writes, missions and commands all need a valid signature.
        if not port.require_signed or message.signed or px4_accepts_unsigned(message.msg_id):
            return False
        port.rejected_unsigned += 1
        if message.name not in port.refused_names:  # once per name: a flood stays one line
            port.refused_names.add(message.name)
            log.warning("rejected unsigned %s on signed %s link", message.name, port.name)
        return True

    # -- parameters ----------------------------------------------------------------------
    def _param_value(self, port: Port, name: str) -> None:
        definition = self.params.definition(name)
        port.send(
            "PARAM_VALUE",
            param_id=name,
            param_value=encode_param_value(self.params[name], definition.param_type),
            param_type=int(definition.param_type),
            param_count=len(self.params),
            param_index=self.params.index_of(name),
        )

    def _on_param_request_list(self, port: Port, message: Message) -> None:
        for name in self.params.names():
            self._param_value(port, name)

    def _on_param_request_read(self, port: Port, message: Message) -> None:
        index = int(message["param_index"])
        name = self.params.name_at(index) if index >= 0 else str(message["param_id"])
        if name is not None and name in self.params:
            self._param_value(port, name)

    def _on_param_set(self, port: Port, message: Message) -> None:
        name = str(message["param_id"])
        if name not in self.params:
            return  # PX4 stays silent for unknown parameters
        kind = self.params.definition(name).param_type
        value = decode_param_value(float(message["param_value"]), kind)
        if name == GAIN_ID_PARAM:
            self._commit_gains(int(value))
        elif name in GAIN_NAMES:
            self._staged[name] = float(value)
            self.params.put(name, value)
        elif self.params.accepts(name, value):
            self.params.put(name, value)
            self._apply_param(name)
        else:
            self.statustext(MAV_SEVERITY_CRITICAL, f"{name}: {value!r} out of range")
        self._param_value(port, name)

    def _apply_param(self, name: str) -> None:
        if name in ("SIH_WIND_N", "SIH_WIND_E"):
            self.vehicle.set_wind(self.params["SIH_WIND_N"], self.params["SIH_WIND_E"])
        elif name == "PRR_GUST_STEPS":
            self.vehicle.gust_steps = int(self.params[name])

    # -- gain sets -----------------------------------------------------------------------
    def _commit_gains(self, gain_id: int) -> None:
        active_id = int(self.params[GAIN_ID_PARAM])
        if gain_id == active_id and not self._staged:
            return  # a repeated commit of the active set (its echo was lost)
        missing = [n for n in GAIN_NAMES if n not in self._staged]
        if missing:
            self._refuse_gains(gain_id, f"{len(missing)} of 48 gains not staged")
            return
        K = np.array([self._staged[n] for n in GAIN_NAMES]).reshape(self.vehicle.K.shape)
        check = self.vehicle.check_gains(K)
        if not check.ok:
            self._refuse_gains(gain_id, check.reason)
            return
        self.vehicle.K = K
        self.params.put(GAIN_ID_PARAM, gain_id)
        self._write_active_gains()
        self.statustext(MAV_SEVERITY_INFO, f"PRR gain set {gain_id} active, {check.reason}")

    def _refuse_gains(self, gain_id: int, reason: str) -> None:
        self._write_active_gains()
        self.statustext(MAV_SEVERITY_CRITICAL, f"PRR gains {gain_id} refused: {reason}")

    def _write_active_gains(self) -> None:
        """PRR_K params show the active matrix again; the staging area starts empty."""
        self._staged.clear()
        for (row, col), value in np.ndenumerate(self.vehicle.K):
            self.params.put(gain_param_name(row, col), float(value))

    # -- commands ------------------------------------------------------------------------
    def _on_command_long(self, port: Port, message: Message) -> None:
        params = tuple(float(message[f"param{i}"]) for i in range(1, 8))
        self._command(
            _Command(int(message["command"]), params, (message.sysid, message.compid), port)
        )

    def _on_command_int(self, port: Port, message: Message) -> None:
        params = (
            *(float(message[f"param{i}"]) for i in range(1, 5)),
            int(message["x"]) / 1e7,
            int(message["y"]) / 1e7,
            float(message["z"]),
        )
        self._command(
            _Command(int(message["command"]), params, (message.sysid, message.compid), port)
        )

    def _command(self, cmd: _Command) -> None:
        try:
            name = Cmd(cmd.command).name.lower()
        except ValueError:
            self._ack(cmd, Result.UNSUPPORTED)
            return
        handler = getattr(self, f"_cmd_{name}", None)
        result = handler(cmd) if handler is not None else Result.UNSUPPORTED
        if result is not None:
            self._ack(cmd, result)

    def _ack(self, cmd: _Command, result: Result) -> None:
        cmd.port.send(
            "COMMAND_ACK",
            command=cmd.command,
            result=int(result),
            progress=0,
            result_param2=0,
            target_system=cmd.sender[0],
            target_component=cmd.sender[1],
        )

    def _cmd_component_arm_disarm(self, cmd: _Command) -> Result | None:
        arm, force = cmd.params[0], _finite_int(cmd.params[1]) == ARM_FORCE_MAGIC
        if arm == 1.0:
            return self._arm(cmd)
        if arm != 0.0:
            return Result.DENIED
        if self.nav.armed and not self.nav.landed and not force:
            self.statustext(MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return Result.DENIED
        self.nav.disarm()
        return Result.ACCEPTED

    def _arm(self, cmd: _Command) -> Result | None:
        if self.nav.armed:
            return Result.ACCEPTED
        if self.gps_faulty():
            self.statustext(MAV_SEVERITY_CRITICAL, "Arming denied: GPS failure")
            return Result.DENIED
        if int(self.params["COM_ARM_AUTH_REQ"]) != 1:
            self.nav.arm()
            return Result.ACCEPTED
        result, send_request = self._auth.check(
            self.t_s, int(self.params["COM_ARM_AUTH_MET"]), float(self.params["COM_ARM_AUTH_TO"])
        )
        if send_request:
            self._send_auth_request()
        if result is None:
            self._pending_arm.append(cmd)
            return None
        if result is Result.ACCEPTED:
            self.nav.arm()
        return result

    def _send_auth_request(self) -> None:
        for port in self.ports:
            port.send(
                "COMMAND_LONG",
                target_system=int(self.params["COM_ARM_AUTH_ID"]),
                target_component=0,
                command=int(Cmd.ARM_AUTHORIZATION_REQUEST),
                confirmation=0,
                param1=float(self.sysid),
                param2=0.0,
                param3=0.0,
                param4=0.0,
                param5=0.0,
                param6=0.0,
                param7=0.0,
            )

    def _on_command_ack(self, port: Port, message: Message) -> None:
        if int(message["command"]) != Cmd.ARM_AUTHORIZATION_REQUEST:
            return
        if int(message["target_system"]) != self.sysid:
            return
        self._resolve_arm(
            self._auth.on_ack(
                self.t_s,
                int(message["result"]),
                int(message["progress"]),
                int(message["result_param2"]),
            )
        )

    def _resolve_arm(self, decision: AuthDecision) -> None:
        if decision.text:
            severity = (
                MAV_SEVERITY_INFO if decision.result is Result.ACCEPTED else MAV_SEVERITY_CRITICAL
            )
            self.statustext(severity, decision.text)
        if decision.result is None:
            return
        pending, self._pending_arm = self._pending_arm, []
        if decision.result is Result.ACCEPTED and pending:
            self.nav.arm()
        for cmd in pending:
            self._ack(cmd, decision.result)

    def _cmd_nav_takeoff(self, cmd: _Command) -> Result:
        altitude_amsl = cmd.params[6]
        relative = (
            altitude_amsl - self.frame.alt_m
            if math.isfinite(altitude_amsl)
            else float(self.params["MIS_TAKEOFF_ALT"])
        )
        if relative <= 0:
            return Result.DENIED
        self.nav.takeoff_alt_m = relative
        self.nav.set_mode(FlightMode.TAKEOFF)
        return Result.ACCEPTED

    def _cmd_nav_land(self, cmd: _Command) -> Result:
        self.nav.set_mode(FlightMode.LAND)
        return Result.ACCEPTED

    def _cmd_nav_return_to_launch(self, cmd: _Command) -> Result:
        self.nav.set_mode(FlightMode.RTL)
        return Result.ACCEPTED

    def _cmd_do_set_mode(self, cmd: _Command) -> Result:
        base, main, sub = (_finite_int(p) for p in cmd.params[:3])
        if base is None or not base & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return Result.DENIED
        return self._set_px4_mode(main, sub)

    def _on_set_mode(self, port: Port, message: Message) -> None:
        custom = int(message["custom_mode"])
        self._set_px4_mode((custom >> 16) & 0xFF, (custom >> 24) & 0xFF)

    def _set_px4_mode(self, main: int | None, sub: int | None) -> Result:
        if main != MainMode.AUTO or sub not in _SUB_TO_MODE:
            self.statustext(MAV_SEVERITY_CRITICAL, "Switching to this mode is not available")
            return Result.TEMPORARILY_REJECTED  # no RC or offboard source in the simulator
        mode = _SUB_TO_MODE[AutoMode(sub)]
        if mode is FlightMode.MISSION and not self.nav.mission.items:
            self.statustext(MAV_SEVERITY_CRITICAL, "Mission rejected: no valid mission")
            return Result.TEMPORARILY_REJECTED
        if mode is FlightMode.TAKEOFF:
            self.nav.takeoff_alt_m = None
        self.nav.set_mode(mode)
        return Result.ACCEPTED

    def _cmd_mission_start(self, cmd: _Command) -> Result:
        first = _finite_int(cmd.params[0]) or 0
        if not self.nav.mission.items:
            return Result.DENIED
        self.nav.set_current(first)
        self.nav.set_mode(FlightMode.MISSION)
        return Result.ACCEPTED

    def _cmd_do_set_mission_current(self, cmd: _Command) -> Result:
        seq = _finite_int(cmd.params[0])
        return Result.ACCEPTED if seq is not None and self.nav.set_current(seq) else Result.DENIED

    def _on_mission_set_current(self, port: Port, message: Message) -> None:
        self.nav.set_current(int(message["seq"]))

    def _cmd_inject_failure(self, cmd: _Command) -> Result:
        if int(self.params["SYS_FAILURE_EN"]) != 1:
            self.statustext(MAV_SEVERITY_CRITICAL, "Failure injection disabled")
            return Result.DENIED
        unit, kind, instance = (_finite_int(p) for p in cmd.params[:3])
        if unit not in (FAILURE_UNIT_MOTOR, FAILURE_UNIT_GPS) or kind is None or not 0 <= kind <= 7:
            return Result.UNSUPPORTED
        self.failures[unit] = kind
        active = kind != FAILURE_TYPE_OK
        cause = Cause.ROTOR if unit == FAILURE_UNIT_MOTOR else Cause.SENSOR
        self.vehicle.set_fault(cause, active)
        what = f"motor {instance or 'all'}" if unit == FAILURE_UNIT_MOTOR else "GPS"
        state = "degraded" if active else "recovered"
        self.statustext(
            MAV_SEVERITY_CRITICAL if active else MAV_SEVERITY_INFO, f"Failure: {what} {state}"
        )
        return Result.ACCEPTED

    def _cmd_set_message_interval(self, cmd: _Command) -> Result:
        msg_id, interval = _finite_int(cmd.params[0]), _finite_int(cmd.params[1])
        if msg_id not in STREAMABLE or interval is None:
            return Result.UNSUPPORTED if msg_id is not None else Result.DENIED
        cmd.port.streams.set_interval(STREAMABLE[msg_id], interval)
        return Result.ACCEPTED

    def _cmd_request_message(self, cmd: _Command) -> Result | None:
        msg_id = _finite_int(cmd.params[0])
        if msg_id not in STREAMABLE:
            return Result.UNSUPPORTED
        self._ack(cmd, Result.ACCEPTED)
        name = STREAMABLE[msg_id]
        cmd.port.send(name, **BUILDERS[name](self))
        return None  # acknowledged before the message, as PX4 does

    def _cmd_request_autopilot_capabilities(self, cmd: _Command) -> Result:
        cmd.port.send("AUTOPILOT_VERSION", **BUILDERS["AUTOPILOT_VERSION"](self))
        return Result.ACCEPTED

    def _cmd_get_home_position(self, cmd: _Command) -> Result:
        cmd.port.send("HOME_POSITION", **BUILDERS["HOME_POSITION"](self))
        return Result.ACCEPTED

    # -- missions ------------------------------------------------------------------------
    def _on_mission(self, items: list[MissionItem]) -> None:
        log.info("mission of %d items installed", len(items))
        self.nav.set_mission([self._nav_item(item) for item in items])

    def _nav_item(self, item: MissionItem) -> NavItem:
        def finite(value: float) -> float:
            return value if math.isfinite(value) else 0.0

        target = None
        if item.frame in (
            Frame.GLOBAL_INT,
            Frame.GLOBAL_RELATIVE_ALT_INT,
            Frame.GLOBAL,
            Frame.GLOBAL_RELATIVE_ALT,
            Frame.GLOBAL_TERRAIN_ALT,
            Frame.GLOBAL_TERRAIN_ALT_INT,
        ) and math.isfinite(item.z):
            altitude = item.z + self.frame.alt_m if item.frame in _RELATIVE_FRAMES else item.z
            if item.x == 0 and item.y == 0:  # "here": PX4 uses the current position
                north, east = self.vehicle.x[0], self.vehicle.x[1]
                down = self.frame.alt_m - altitude
            else:
                north, east, down = self.frame.to_ned(item.x / 1e7, item.y / 1e7, altitude)
            target = np.array([north, east, down], dtype=float)
        if item.command == Cmd.NAV_LAND and item.x == 0 and item.y == 0:
            target = None
        return NavItem(
            seq=item.seq,
            command=item.command,
            target=target,
            acceptance_m=finite(item.param2) if item.command == Cmd.NAV_WAYPOINT else 0.0,
            hold_s=max(finite(item.param1), 0.0)
            if item.command in (Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_TIME)
            else 0.0,
            speed_m_s=finite(item.param2) if item.command == Cmd.DO_CHANGE_SPEED else 0.0,
        )

    def _on_reached(self, seq: int) -> None:
        log.info("mission item %d reached", seq)
        for port in self.ports:
            port.send("MISSION_ITEM_REACHED", seq=seq)
            port.send("MISSION_CURRENT", **BUILDERS["MISSION_CURRENT"](self))

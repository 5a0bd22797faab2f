"""The vehicle's MAVLink side: PX4-style dispatch of messages and commands, and telemetry.

:class:`Autopilot` assembles the simulated vehicle (:mod:`sim.vehicle`), its navigator
(:mod:`sim.flight`), the commander (:mod:`sim.commander`), failsafes, battery, the parameter
and mission servers and the links.  It is driven by :mod:`sim.runner`: ``step()`` once per
10 ms of simulated time and ``handle()`` for every received message, dispatched through one
explicit table of message names.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from prreach_gcs.domain import DEFAULT_HAZARD_MODEL, HazardModelName
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import MavlinkEndpoint, Message, px4_accepts_unsigned
from prreach_gcs.link.ids import BatteryCharge, Command, MavState, ModeFlag, Result, Sensor
from sim.battery import Battery
from sim.commander import Commander, CommandRequest, custom_mode_of
from sim.constants import ALL_SENSORS
from sim.failsafe import Failsafes
from sim.flight import FlightMode, Navigator
from sim.lists import ListInstaller
from sim.mission_server import MissionServer
from sim.offboard import ExternalControl
from sim.param_server import ParamServer
from sim.params import ParamStore, default_params
from sim.ports import Handler, Port
from sim.telemetry import API_RATES_HZ, BUILDERS, GCS_RATES_HZ, STREAMABLE, Streams, VehicleView
from sim.vehicle import DT_S, Vehicle

__all__ = ["Autopilot", "Port"]

log = logging.getLogger("sim")

_MANUAL_MODES = (FlightMode.POSCTL, FlightMode.ORBIT)
_FAILSAFE_EVERY = 10  # model steps between failsafe checks (10 Hz)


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
    hazard_model
        What each cause does to the airframe (:class:`~sim.vehicle.Vehicle`).
    """

    def __init__(
        self,
        *,
        instance: int,
        home: LocalFrame,
        rng: np.random.Generator,
        gust_steps: int,
        wall_clock: Callable[[], float],
        hazard_model: HazardModelName = DEFAULT_HAZARD_MODEL,
    ) -> None:
        self.sysid = 1 + instance
        self.compid = 1
        self.frame = home
        self.t_s = 0.0
        self._steps = 0
        self.params = ParamStore(default_params(self.sysid, gust_steps))
        self.vehicle = Vehicle(rng, gust_steps, hazard_model)
        self.nav = Navigator(self.vehicle, self.params, self._on_reached, self.statustext)
        self.external = ExternalControl(home)
        self.battery = Battery(self.params)
        self.ports: list[Port] = []
        self.commander = Commander(
            nav=self.nav,
            vehicle=self.vehicle,
            params=self.params,
            home=home,
            external=self.external,
            statustext=self.statustext,
            clock=lambda: self.t_s,
            send_auth_request=self._send_auth_request,
            ack=self._ack,
        )
        self.failsafes = Failsafes(
            nav=self.nav,
            params=self.params,
            battery=self.battery,
            external=self.external,
            statustext=self.statustext,
            fence_violation=lambda: self.commander.fence.violation(self.vehicle.x[:3], self.params),
            follow_sticks=self.commander.follow_sticks,
        )
        self.param_server = ParamServer(
            self.params, self.vehicle, self.statustext, self._apply_param
        )
        installer = ListInstaller(
            home=home,
            params=self.params,
            nav=self.nav,
            commander=self.commander,
            statustext=self.statustext,
        )
        self.missions = MissionServer(installer.install, clock=wall_clock)
        self._global_at: tuple[float, tuple[int, int, float]] | None = None
        self._logged_mode = (self.nav.mode, self.nav.armed)
        self._handlers: dict[str, Handler] = {
            **self.param_server.handlers(),
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "COMMAND_ACK": self._on_command_ack,
            "SET_MODE": self._on_set_mode,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_setpoint,
            "MANUAL_CONTROL": self._on_manual_control,
        }
        self._commands: dict[int, Callable[[CommandRequest], Result | None]] = {
            **self.commander.handlers(),
            Command.SET_MESSAGE_INTERVAL: self._set_message_interval,
            Command.REQUEST_MESSAGE: self._request_message,
            Command.REQUEST_AUTOPILOT_CAPABILITIES: self._send_once("AUTOPILOT_VERSION"),
            Command.GET_HOME_POSITION: self._send_once("HOME_POSITION"),
        }

    def add_port(self, name: str, endpoint: MavlinkEndpoint, *, api: bool) -> Port:
        port = Port(
            name, endpoint, Streams(API_RATES_HZ if api else GCS_RATES_HZ), endpoint.signing
        )
        self.ports.append(port)
        return port

    # -- what telemetry reads ------------------------------------------------------------
    def global_position(self) -> tuple[int, int, float]:
        """Latitude and longitude (1e-7 degrees) and altitude AMSL (m), once per step."""
        if self._global_at is None or self._global_at[0] != self.t_s:
            lat, lon, alt = self.frame.to_wgs84(*self.vehicle.x[:3])
            position = (int(np.rint(lat * 1e7)), int(np.rint(lon * 1e7)), float(alt))
            self._global_at = (self.t_s, position)
        return self._global_at[1]

    def mode_bits(self) -> tuple[int, int]:
        base = ModeFlag.CUSTOM_MODE_ENABLED | ModeFlag.GUIDED_ENABLED
        base |= ModeFlag.STABILIZE_ENABLED
        if self.nav.mode in _MANUAL_MODES:
            base |= ModeFlag.MANUAL_INPUT_ENABLED
        else:
            base |= ModeFlag.AUTO_ENABLED
        if self.nav.armed:
            base |= ModeFlag.SAFETY_ARMED
        return base, custom_mode_of(self.nav.mode)

    def sensor_health(self) -> int:
        health = ALL_SENSORS
        if self.commander.motor_faulty():
            health &= ~Sensor.MOTOR_OUTPUTS
        if self.commander.gps_faulty():
            health &= ~(Sensor.GPS | Sensor.PREARM_CHECK)
        if self.failsafes.breach is not None:
            health &= ~Sensor.GEOFENCE
        if self.battery.reading().charge >= BatteryCharge.CRITICAL:
            health &= ~Sensor.BATTERY
        return health

    def view(self) -> VehicleView:
        base, custom = self.mode_bits()
        mission = self.nav.mission
        wind = self.vehicle.wind_model
        return VehicleView(
            t_s=self.t_s,
            sysid=self.sysid,
            home=self.frame,
            x=self.vehicle.x.copy(),
            global_position=self.global_position(),
            base_mode=base,
            custom_mode=custom,
            system_status=MavState.ACTIVE if self.nav.armed else MavState.STANDBY,
            sensor_health=self.sensor_health(),
            gps_faulty=self.commander.gps_faulty(),
            landed_state=self.nav.landed_state,
            mission_seq=mission.current,
            mission_total=len(mission.items),
            mission_checksum=self.missions.checksum,
            mission_state=mission.state,
            in_mission_mode=self.nav.mode is FlightMode.MISSION,
            wind_n_e=self.vehicle.wind_estimate_m_s(),
            wind_sigma_m_s=wind.sigma / wind.drag_n_per_m_s,
            battery=self.battery.reading(),
            orbit=self.commander.active_orbit(),
        )

    # -- the loop ------------------------------------------------------------------------
    def step(self) -> None:
        """One model step, then whatever telemetry is due."""
        self.t_s += DT_S
        self._steps += 1
        self.nav.update(self.t_s)
        if (self.nav.mode, self.nav.armed) != self._logged_mode:
            self._logged_mode = (self.nav.mode, self.nav.armed)
            log.info("mode %s, %s", self.nav.mode.name, "armed" if self.nav.armed else "disarmed")
        flying = self.nav.armed and not self.nav.landed
        self.battery.drain(DT_S, flying=flying, thrust_ratio=self.vehicle.thrust_ratio)
        self.commander.tick(self.t_s)
        if self._steps % _FAILSAFE_EVERY == 0:
            self.failsafes.check(self.t_s)
        view: VehicleView | None = None
        for port in self.ports:
            for name in port.streams.due(self.t_s):
                view = view or self.view()
                fields = BUILDERS[name](view)
                if fields is not None:  # a status with nothing to report is not sent, as PX4's
                    port.send(name, **fields)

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
        handler = self._handlers.get(message.name)
        try:
            if handler is not None:
                handler(port, message)
            elif self.missions.handles(message.name):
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
        target = message.get("target_system", message.get("target"))
        return target is None or target in (0, self.sysid)

    def _refused_unsigned(self, port: Port, message: Message) -> bool:
        # As PX4 with signing required: only RADIO_STATUS, ADSB_VEHICLE and COLLISION pass
        # unsigned; parameter writes and reads, missions and commands need a valid signature.
        if not port.require_signed or message.signed or px4_accepts_unsigned(message.msg_id):
            return False
        port.rejected_unsigned += 1
        if message.name not in port.refused_names:  # once per name: a flood stays one line
            port.refused_names.add(message.name)
            log.warning("rejected unsigned %s on signed %s link", message.name, port.name)
        return True

    def _apply_param(self, name: str) -> None:
        if name in ("SIH_WIND_N", "SIH_WIND_E"):
            self.vehicle.set_wind(self.params["SIH_WIND_N"], self.params["SIH_WIND_E"])
        elif name == "PRR_GUST_STEPS":
            self.vehicle.gust_steps = int(self.params[name])

    # -- messages ------------------------------------------------------------------------
    def _on_command_long(self, port: Port, message: Message) -> None:
        params = tuple(float(message[f"param{i}"]) for i in range(1, 8))
        sender = (message.sysid, message.compid)
        self._command(CommandRequest(int(message["command"]), params, sender, port))

    def _on_command_int(self, port: Port, message: Message) -> None:
        params = (
            *(float(message[f"param{i}"]) for i in range(1, 5)),
            int(message["x"]) / 1e7,
            int(message["y"]) / 1e7,
            float(message["z"]),
        )
        sender = (message.sysid, message.compid)
        self._command(CommandRequest(int(message["command"]), params, sender, port))

    def _on_command_ack(self, port: Port, message: Message) -> None:
        if int(message["command"]) != Command.ARM_AUTHORIZATION_REQUEST:
            return
        if int(message["target_system"]) != self.sysid:
            return
        self.commander.on_auth_ack(
            int(message["result"]), int(message["progress"]), int(message["result_param2"])
        )

    def _on_set_mode(self, port: Port, message: Message) -> None:
        custom = int(message["custom_mode"])
        self.commander.set_px4_mode((custom >> 16) & 0xFF, (custom >> 24) & 0xFF)

    def _on_mission_set_current(self, port: Port, message: Message) -> None:
        self.nav.set_current(int(message["seq"]))

    def _on_setpoint(self, port: Port, message: Message) -> None:
        self.external.on_setpoint(message, self.t_s)
        if self.nav.mode is FlightMode.OFFBOARD and self.external.setpoint_at_s == self.t_s:
            self.commander.follow_offboard()

    def _on_manual_control(self, port: Port, message: Message) -> None:
        self.external.on_manual_control(message, self.t_s)
        if self.nav.mode is FlightMode.POSCTL:
            self.commander.follow_sticks()

    # -- commands ------------------------------------------------------------------------
    def _command(self, cmd: CommandRequest) -> None:
        handler = self._commands.get(cmd.command)
        result = handler(cmd) if handler is not None else Result.UNSUPPORTED
        if result is not None:
            self._ack(cmd, result)

    def _ack(self, cmd: CommandRequest, result: Result) -> None:
        cmd.port.send(
            "COMMAND_ACK",
            command=cmd.command,
            result=int(result),
            progress=0,
            result_param2=0,
            target_system=cmd.sender[0],
            target_component=cmd.sender[1],
        )

    def _send_auth_request(self) -> None:
        for port in self.ports:
            port.send(
                "COMMAND_LONG",
                target_system=int(self.params["COM_ARM_AUTH_ID"]),
                target_component=0,
                command=int(Command.ARM_AUTHORIZATION_REQUEST),
                confirmation=0,
                param1=float(self.sysid),
                **{f"param{i}": 0.0 for i in range(2, 8)},
            )

    def _set_message_interval(self, cmd: CommandRequest) -> Result:
        msg_id, interval = _finite_int(cmd.params[0]), _finite_int(cmd.params[1])
        if msg_id not in STREAMABLE or interval is None:
            return Result.UNSUPPORTED if msg_id is not None else Result.DENIED
        cmd.port.streams.set_interval(STREAMABLE[msg_id], interval)
        return Result.ACCEPTED

    def _request_message(self, cmd: CommandRequest) -> Result | None:
        msg_id = _finite_int(cmd.params[0])
        if msg_id not in STREAMABLE:
            return Result.UNSUPPORTED
        fields = BUILDERS[STREAMABLE[msg_id]](self.view())
        if fields is None:  # nothing to report (ORBIT_EXECUTION_STATUS while not orbiting)
            return Result.FAILED
        self._ack(cmd, Result.ACCEPTED)
        cmd.port.send(STREAMABLE[msg_id], **fields)
        return None  # acknowledged before the message, as PX4 does

    def _send_once(self, name: str) -> Callable[[CommandRequest], Result]:
        def send(cmd: CommandRequest) -> Result:
            fields = BUILDERS[name](self.view())
            if fields is None:
                return Result.FAILED
            cmd.port.send(name, **fields)
            return Result.ACCEPTED

        return send

    def _on_reached(self, seq: int) -> None:
        log.info("mission item %d reached", seq)
        view = self.view()
        for port in self.ports:
            port.send("MISSION_ITEM_REACHED", seq=seq)
            port.send("MISSION_CURRENT", **BUILDERS["MISSION_CURRENT"](view))

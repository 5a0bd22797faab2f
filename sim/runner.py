"""Run one simulated vehicle: sockets, the simulated clock, signals and logging.

Ports as PX4 SITL instance ``i``: the GCS link binds UDP ``18570 + i`` and sends to
``127.0.0.1:14550 + i``; the API link binds ``14580 + i`` and sends to ``14540 + i``.
The model steps at 100 Hz of simulated time; ``speed`` scales simulated time against the
wall clock (``inf`` runs as fast as the CPU allows).  ``time_boot_ms`` is simulated time,
so it stays monotonic at any speed.
"""

from __future__ import annotations

import argparse
import logging
import math
import select
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass
from types import FrameType

import numpy as np

from prreach_gcs.domain import DEFAULT_HAZARD_MODEL, HazardModelName
from prreach_gcs.geodesy import LocalFrame
from prreach_gcs.link import MavlinkEndpoint, SigningKeyError, load_signing_key
from sim.autopilot import Autopilot
from sim.options import DEFAULT_HOME, add_arguments
from sim.vehicle import DT_S

__all__ = ["SimConfig", "Simulator", "main", "run"]

log = logging.getLogger("sim")

GCS_LOCAL_BASE, GCS_REMOTE_BASE = 18570, 14550
API_LOCAL_BASE, API_REMOTE_BASE = 14580, 14540
_MAX_STEPS_PER_WAKE = 50  # keep answering the links while catching up


@dataclass(frozen=True)
class SimConfig:
    """Everything a simulator run is configured with."""

    instance: int = 0
    home: tuple[float, float, float] = DEFAULT_HOME
    speed: float = 1.0
    seed: int = 0
    gust_steps: int = 10
    hazard_model: HazardModelName = DEFAULT_HAZARD_MODEL
    signing_key: bytes | None = None
    host: str = "127.0.0.1"


class Simulator:
    """An :class:`~sim.autopilot.Autopilot` wired to its two UDP links."""

    def __init__(self, config: SimConfig) -> None:
        if not config.speed > 0:
            raise ValueError(f"speed must be positive, got {config.speed}")
        self.config = config
        i = config.instance
        self.autopilot = Autopilot(
            instance=i,
            home=LocalFrame(*config.home),
            rng=np.random.default_rng(config.seed),
            gust_steps=config.gust_steps,
            wall_clock=time.monotonic,
            hazard_model=config.hazard_model,
        )
        sysid = self.autopilot.sysid
        gcs = MavlinkEndpoint(
            GCS_LOCAL_BASE + i,
            (config.host, GCS_REMOTE_BASE + i),
            sysid=sysid,
            compid=1,
            signing_key=config.signing_key,
        )
        try:
            api = MavlinkEndpoint(
                API_LOCAL_BASE + i, (config.host, API_REMOTE_BASE + i), sysid=sysid, compid=1
            )
        except OSError:
            gcs.close()
            raise
        self.ports = [
            self.autopilot.add_port("gcs", gcs, api=False),
            self.autopilot.add_port("api", api, api=True),
        ]
        self._stop = False

    def stop(self, *_args: object) -> None:
        self._stop = True

    def run(self, duration_s: float = math.inf) -> None:
        """Run until :meth:`stop` (or ``duration_s`` of simulated time)."""
        speed = self.config.speed
        wall0, sim0 = time.monotonic(), self.autopilot.t_s
        while not self._stop and self.autopilot.t_s - sim0 < duration_s:
            target = sim0 + (time.monotonic() - wall0) * speed
            steps = 0
            while self.autopilot.t_s + DT_S <= target + 1e-12 or (math.isinf(speed) and steps == 0):
                self.autopilot.step()
                steps += 1
                if steps >= _MAX_STEPS_PER_WAKE:
                    break
            wait = (
                0.0 if math.isinf(speed) else max(0.0, (self.autopilot.t_s + DT_S - target) / speed)
            )
            self._serve(wait)

    def _serve(self, wait_s: float) -> None:
        ready, _, _ = select.select([p.endpoint for p in self.ports], [], [], wait_s)
        for port in self.ports:
            if port.endpoint in ready:
                for message in port.endpoint.poll(0.0):
                    self.autopilot.handle(port, message)
        self.autopilot.tick_links()

    def close(self) -> None:
        for port in self.ports:
            port.endpoint.close()


def run(args: argparse.Namespace) -> int:
    """Run a simulator from parsed arguments; returns the exit code."""
    logging.basicConfig(
        level=args.log_level.upper(),
        format=f"%(asctime)s sim[{args.instance}] %(levelname)s %(message)s",
    )
    try:
        key = None if args.signing_key is None else load_signing_key(args.signing_key)
    except SigningKeyError as error:
        log.error("%s", error)
        return 2
    config = SimConfig(
        instance=args.instance,
        home=args.home,
        speed=args.speed,
        seed=args.seed,
        gust_steps=args.gust_steps,
        hazard_model=args.hazard_model,
        signing_key=key,
    )
    try:
        simulator = Simulator(config)
    except OSError as error:
        log.error("cannot bind the ports of instance %d: %s", args.instance, error)
        return 2

    def _on_signal(signum: int, _frame: FrameType | None) -> None:
        log.info("signal %d: shutting down", signum)
        simulator.stop()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    i = args.instance
    log.info(  # its "GCS udp" is sim.harness.READY_TEXT: clients wait for this line
        "instance %d (sysid %d) home %s speed %s: GCS udp %d -> %d, API udp %d -> %d%s",
        i,
        simulator.autopilot.sysid,
        config.home,
        config.speed,
        GCS_LOCAL_BASE + i,
        GCS_REMOTE_BASE + i,
        API_LOCAL_BASE + i,
        API_REMOTE_BASE + i,
        ", GCS link signed" if config.signing_key else "",
    )
    try:
        simulator.run(args.duration)
    finally:
        simulator.close()
        log.info("stopped at t=%.2f s simulated", simulator.autopilot.t_s)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim", description="PX4-style SITL simulator")
    add_arguments(parser)
    return run(parser.parse_args(argv))

"""Fixtures of the simulator tests: a MAVSDK connection on the API link, and a pymavlink
ground station on the GCS link that keeps every STATUSTEXT it sees.

MAVSDK 4 runs MAVSDK's C++ core in-process (``libcmavsdk.so`` through ctypes); it listens with
``udpin://0.0.0.0:14540+i`` and speaks only after hearing the vehicle.  Every wait is a
condition with a deadline.
"""

from __future__ import annotations

import math
import queue
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk

from prreach_gcs.link import MavlinkEndpoint, Message, wait_for
from sim.harness import SimProcess, poll_until

SPEED = 20.0
# MAVSDK hears the vehicle within a second on a quiet machine; on a loaded one (several test
# runs on two cores) the simulator's start and MAVSDK's discovery can take far longer.  A bound
# on a condition, not a sleep: a healthy run waits no longer than it must.
FIRST_AUTOPILOT_S = 90.0


@contextmanager
def streaming(send: Callable[[], None], period_s: float) -> Iterator[None]:
    """Call ``send`` every ``period_s`` (a setpoint or stick stream) while the block runs."""
    stop = threading.Event()

    def loop() -> None:
        send()
        while not stop.wait(period_s):
            send()

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    stop.wait(2 * period_s)  # the stream has begun
    try:
        yield
    finally:
        stop.set()
        thread.join()


def until(condition: Callable[[], Any], timeout_s: float, what: str) -> Any:
    try:
        return poll_until(condition, timeout_s, what, interval_s=0.02)
    except TimeoutError as timeout:
        pytest.fail(str(timeout))


def _autopilot(mavsdk: Mavsdk, sim: SimProcess) -> object | None:
    """MAVSDK's first autopilot if it has one within a second; fails at once if the simulator
    has exited (no waiting out the deadline for a vehicle that is gone)."""
    process = sim.process
    if process is not None and process.poll() is not None:
        pytest.fail(f"the simulator exited ({process.returncode}):\n{sim.log_text()}")
    return mavsdk.first_autopilot(1.0)


@pytest.fixture
def vehicle(sims, request) -> Iterator[tuple[SimProcess, object]]:
    """A simulator at ``SPEED`` and the MAVSDK system flying it; indirect parametrisation gives
    the speed, or a dict of :meth:`SimPool.start`'s arguments."""
    param = getattr(request, "param", SPEED)
    sim = sims.start(**{"speed": SPEED, **(param if isinstance(param, dict) else {"speed": param})})
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mavsdk.add_any_connection(f"udpin://0.0.0.0:{sim.ports['api_client']}")
    system = until(lambda: _autopilot(mavsdk, sim), FIRST_AUTOPILOT_S, "MAVSDK's first autopilot")
    try:
        yield sim, system
    finally:
        mavsdk.destroy()


class Gcs:
    """A pymavlink ground station (a :class:`~prreach_gcs.link.Transport`) that records the
    vehicle's STATUSTEXTs, so protocol clients can be used while nothing said is lost.

    A reader thread empties the socket all the time: at 20x speed the telemetry of one
    unread second would overflow the UDP receive buffer and drop what was said.
    """

    def __init__(self, link: MavlinkEndpoint, target: int) -> None:
        self.link = link
        self.target = target
        self.texts: list[str] = []
        self._unread: list[Message] = []
        self._inbox: queue.Queue[list[Message]] = queue.Queue()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            batch = self.link.poll(0.05)
            if batch:
                self.texts += [str(m["text"]) for m in batch if m.name == "STATUSTEXT"]
                self._inbox.put(batch)

    def close(self) -> None:
        self._stop.set()
        self._reader.join()

    def send(self, name: str, **fields: Any) -> None:
        self.link.send(name, **fields)

    def poll(self, timeout_s: float) -> list[Message]:
        if self._unread:
            batch, self._unread = self._unread, []
            return batch
        try:
            batch = self._inbox.get(timeout=max(timeout_s, 0.001))
        except queue.Empty:
            return []
        while not self._inbox.empty():
            batch += self._inbox.get_nowait()
        return batch

    def unread(self, messages: list[Message]) -> None:
        self._unread = messages + self._unread

    def wait(self, predicate: Callable[[Message], bool], timeout_s: float) -> Message | None:
        return wait_for(self, predicate, timeout_s)

    def said(self, fragment: str, timeout_s: float = 5.0) -> str:
        """The first STATUSTEXT containing ``fragment`` (waits for it)."""

        def found() -> str | None:
            return next((t for t in list(self.texts) if fragment in t), None)

        return until(found, timeout_s, f"STATUSTEXT {fragment!r}; got {self.texts}")

    def command_int(self, command: int, *params: float, frame: int = 0) -> int:
        """COMMAND_INT with params 1-4, then lat, lon (degrees) and z; the ACK's result."""
        p1, p2, p3, p4, lat, lon, z = (*params, *([math.nan] * (7 - len(params))))
        self.send(
            "COMMAND_INT",
            target_system=self.target,
            target_component=1,
            frame=frame,
            command=command,
            current=0,
            autocontinue=0,
            param1=p1,
            param2=p2,
            param3=p3,
            param4=p4,
            x=round(lat * 1e7) if math.isfinite(lat) else 0,
            y=round(lon * 1e7) if math.isfinite(lon) else 0,
            z=z,
        )
        ack = self.wait(lambda m: m.name == "COMMAND_ACK" and m["command"] == command, 3.0)
        assert ack is not None, f"no COMMAND_ACK for {command}"
        return int(ack["result"])

    def latest(self, name: str, timeout_s: float = 3.0) -> Message:
        message = self.wait(lambda m: m.name == name and m.sysid == self.target, timeout_s)
        assert message is not None, f"no {name}"
        return message


@pytest.fixture
def gcs_of(gcs_link) -> Iterator[Callable[[SimProcess], Gcs]]:
    """A :class:`Gcs` on a simulator's GCS port (closed after the test)."""
    opened: list[Gcs] = []

    def open_gcs(sim: SimProcess) -> Gcs:
        opened.append(Gcs(gcs_link(sim), 1 + sim.instance))
        return opened[-1]

    yield open_gcs
    for gcs in opened:
        gcs.close()

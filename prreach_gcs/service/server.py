"""The ground service: MAVLink links, vehicle discovery, one session per vehicle.

``GroundService(urls, ...)`` opens one endpoint per URL (``udpin:HOST:PORT`` listens, as
QGroundControl on 14550 does, and answers the address its vehicle's heartbeats come from;
``udpout:HOST:PORT`` sends there from an ephemeral port), and starts a
:class:`~prreach_gcs.service.vehicle.VehicleSession` for the vehicle of each link: the first
autopilot it hears, or the configured system ids.  Online solves and assessments of every
vehicle (and the API's, given :meth:`GroundService.assessments`) share one bounded worker pool
of processes (:mod:`prreach_gcs.service.workers`), hazard responses first.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Literal

from prreach_gcs.link import LinkRouter, MavlinkEndpoint, Message, load_signing_key, open_endpoint
from prreach_gcs.link.ids import MavAutopilot, MavType
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.service.geometry import PngRenderer
from prreach_gcs.service.lease import LeaseKeeper, vehicle_lease_key
from prreach_gcs.service.online import OnlineSolver
from prreach_gcs.service.priority import ResponsesInProgress
from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
from prreach_gcs.service.workers import (
    DEFAULT_MAX_QUEUED,
    Priority,
    WorkPool,
    process_pool,
    thread_pool,
)
from prreach_gcs.store import Store
from prreach_gcs.store.access import assign_vehicle

__all__ = ["DEFAULT_URL", "SWITCH_INTERVAL_S", "GroundService", "ServiceOptions", "signing_keys"]

log = logging.getLogger(__name__)

DEFAULT_URL = "udpin:0.0.0.0:14550"
AUTOPILOT_COMPONENT = 1
MAX_VEHICLES_PER_LINK = 8  # sessions (threads, memory) per link are bounded by configuration
# Interpreter thread switch interval for processes running the service (``sys.setswitchinterval``,
# set by the commands, which own the process).  A solve in a worker thread holds the GIL for
# the default 5 ms between switches, and a gain upload is ~100 round trips that each wait for
# a switch: 0.5 ms keeps the upload's tail short while solves run.
SWITCH_INTERVAL_S = 0.0005
# A session commands only while its lease has this long left: a gain upload (~100 round
# trips) then finishes before any other replica could take the vehicle.
COMMAND_MARGIN_S = 1.0


@dataclass(frozen=True)
class ServiceOptions:
    """How a :class:`GroundService` speaks and works (``serve``'s flags of the same names)."""

    sysid: int = 245  # ours on MAVLink (the vehicle's COM_ARM_AUTH_ID)
    workers: int = 2  # processes of the worker pool
    operator: str | None = None  # the organisation its newly heard vehicles are assigned to
    vehicles: tuple[int, ...] = ()  # the system ids each link serves (default: its first)


def signing_keys(specs: Sequence[str], urls: Sequence[str]) -> dict[str, bytes]:
    """``FILE`` keys every link, ``URL=FILE`` one of ``urls`` (later specs win)."""
    keys: dict[str, bytes] = {}
    for spec in specs:
        url, separator, path = spec.partition("=")
        if not separator:
            keys.update(dict.fromkeys(urls, load_signing_key(spec)))
        elif url in urls:
            keys[url] = load_signing_key(path)
        else:
            raise ValueError(f"--signing-key {spec}: {url} is not one of the --mavlink links")
    return keys


def _open_all(
    urls: Sequence[str], sysid: int, compid: int, keys: Mapping[str, bytes]
) -> list[tuple[str, MavlinkEndpoint]]:
    """An endpoint per URL; none stays open if one cannot be opened."""
    opened: list[tuple[str, MavlinkEndpoint]] = []
    try:
        for url in urls:
            endpoint = open_endpoint(url, sysid=sysid, compid=compid, signing_key=keys.get(url))
            opened.append((url, endpoint))
    except (OSError, ValueError):
        for _, endpoint in opened:
            endpoint.close()
        raise
    return opened


def _follow(endpoint: MavlinkEndpoint, heartbeat: Message) -> None:
    """Answer the address the vehicle's heartbeats come from; move only on a signed one."""
    if endpoint.learn_remote or heartbeat.peer is None or heartbeat.peer == endpoint.remote:
        return
    if endpoint.remote is None or heartbeat.signed:
        if endpoint.remote is not None:
            log.info("system %d moved from %s to %s", heartbeat.sysid, endpoint.remote,
                     heartbeat.peer)  # fmt: skip
        endpoint.remote = heartbeat.peer


class GroundService:
    """Links, discovery and sessions; :meth:`stop` ends every thread it started."""

    def __init__(
        self,
        urls: Sequence[str],
        *,
        store: Store,
        hazard_map: NamedMap,
        config: ServiceConfig | None = None,
        options: ServiceOptions = ServiceOptions(),
        compid: int = 190,
        max_queued: int = DEFAULT_MAX_QUEUED,
        work_in: Literal["processes", "threads"] = "processes",
        render_png: PngRenderer | None = None,
        signing_keys: Mapping[str, bytes] | None = None,
    ) -> None:
        self.vehicles = frozenset(options.vehicles)
        if len(self.vehicles) > MAX_VEHICLES_PER_LINK or not all(
            1 <= v <= 255 for v in self.vehicles
        ):
            raise ValueError(
                f"--vehicle: at most {MAX_VEHICLES_PER_LINK} system ids in 1..255, got "
                f"{sorted(self.vehicles)}"
            )
        self._ignored: set[tuple[str, int]] = set()
        self.store, self.map = store, hazard_map
        self.operator = options.operator
        self.render_png = render_png
        self.responses = ResponsesInProgress()  # every vehicle's, for the API to give way to
        self.config = config or ServiceConfig()
        self.sysid = options.sysid
        self.routers = {
            url: LinkRouter(endpoint)
            for url, endpoint in _open_all(urls, self.sysid, compid, signing_keys or {})
        }
        # After the links: a bad URL must leave no worker behind.  Threads only to compare
        # (bench_response): a solve there holds this process's GIL.
        workers = options.workers
        self.work: WorkPool = (
            process_pool(hazard_map, self.config.assessment, workers, max_queued=max_queued)
            if work_in == "processes"
            else thread_pool(workers, max_queued=max_queued)
        )
        # The in-process half of every online solve (maps, models, LQR gains), shared.
        self.solver = OnlineSolver(hazard_map.maps, self.config.assessment)
        self.sessions: dict[str, VehicleSession] = {}
        # Replicas on one database share vehicles: a session commands only under its lease.
        self.leases = LeaseKeeper(store, ttl_s=self.config.lease_ttl_s)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(
                target=self._discover, args=(url, router), daemon=True, name=f"discover-{url}"
            )
            for url, router in self.routers.items()
        ]

    def start(self) -> GroundService:
        self.leases.start()
        for thread in self._threads:
            thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        # First: whoever waits for a solve or an assessment returns now, and no worker
        # outlives the service.
        self.work.close()
        with self._lock:
            sessions = list(self.sessions.values())
        for session in sessions:
            session.stop()
        self.leases.stop()  # after the sessions: none may command once the lease is given back
        for router in self.routers.values():
            router.close()

    def assessments(self) -> Executor:
        """Where the API's assessments run: this pool, behind every hazard response."""
        return self.work.executor(Priority.ASSESSMENT)

    def session(self, sysid: int) -> VehicleSession | None:
        """The session of system ``sysid`` on any link (the first found)."""
        with self._lock:
            return next((s for s in self.sessions.values() if s.sysid == sysid), None)

    def live_sessions(self) -> list[VehicleSession]:
        with self._lock:
            return list(self.sessions.values())

    def _discover(self, url: str, router: LinkRouter) -> None:
        channel = router.subscribe()
        while not self._stop.is_set():
            for message in channel.poll(0.2):
                if message.name != "HEARTBEAT" or message.compid != AUTOPILOT_COMPONENT:
                    continue
                if message["type"] == MavType.GCS or message["autopilot"] == MavAutopilot.INVALID:
                    continue
                if self._is_vehicle(url, message.sysid):
                    _follow(router.endpoint, message)
                    self._ensure_session(url, router, message.sysid)
        channel.close()

    def _is_vehicle(self, url: str, sysid: int) -> bool:
        """A link serves the configured system ids, or else the first autopilot it hears;
        any other system id (a spoofer's, a stray vehicle's) is ignored, and said so once."""
        with self._lock:
            on_link = {s.sysid for key, s in self.sessions.items() if key.startswith(f"{url}#")}
        if sysid in on_link:
            return True
        if (sysid in self.vehicles) if self.vehicles else not on_link:
            return True
        if (url, sysid) not in self._ignored:
            self._ignored.add((url, sysid))  # at most 255 per link
            log.warning("%s: ignoring system %d (this link serves %s)", url, sysid,
                        sorted(self.vehicles or on_link))  # fmt: skip
        return False

    def _ensure_session(self, url: str, router: LinkRouter, vehicle_sysid: int) -> None:
        key = f"{url}#{vehicle_sysid}"
        with self._lock:
            if key in self.sessions:
                return
            log.info("vehicle %d heard on %s", vehicle_sysid, url)
            lease = vehicle_lease_key(vehicle_sysid)
            self.sessions[key] = VehicleSession(
                router=router,
                key=key,
                sysid=vehicle_sysid,
                gcs_sysid=self.sysid,
                store=self.store,
                hazard_map=self.map,
                work=self.work,
                solver=self.solver,
                config=self.config,
                may_command=lambda: self.leases.holds(lease, for_s=COMMAND_MARGIN_S),
                render_png=self.render_png,
                responses=self.responses,
            )
            self.sessions[key].start()
            self.leases.watch(lease, self.sessions[key].on_lease)
            if self.operator is not None:
                assign_vehicle(self.store, self.sessions[key].vehicle_id, self.operator)

"""The ground service: MAVLink links, vehicle discovery, one session per vehicle.

``GroundService(urls, ...)`` opens one endpoint per URL (``udpin:HOST:PORT`` listens and
answers whoever spoke, as QGroundControl on 14550 does; ``udpout:HOST:PORT`` sends there from
an ephemeral port), and starts a :class:`~prreach_gcs.service.vehicle.VehicleSession` for every
autopilot whose HEARTBEAT it hears.  Online solves of every vehicle share one worker pool.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from prreach_gcs.link import LinkRouter, open_endpoint
from prreach_gcs.link.ids import MavAutopilot, MavType
from prreach_gcs.maps.registry import NamedMap
from prreach_gcs.service.geometry import PngRenderer
from prreach_gcs.service.vehicle import ServiceConfig, VehicleSession
from prreach_gcs.store import Store
from prreach_gcs.store.access import assign_vehicle

__all__ = ["DEFAULT_URL", "SWITCH_INTERVAL_S", "GroundService"]

log = logging.getLogger(__name__)

DEFAULT_URL = "udpin:0.0.0.0:14550"
AUTOPILOT_COMPONENT = 1
# Interpreter thread switch interval for processes running the service (``sys.setswitchinterval``,
# set by the commands, which own the process).  A solve in a worker thread holds the GIL for
# the default 5 ms between switches, and a gain upload is ~100 round trips that each wait for
# a switch: 0.5 ms keeps the upload's tail short while solves run.
SWITCH_INTERVAL_S = 0.0005


class GroundService:
    """Links, discovery and sessions; :meth:`stop` ends every thread it started."""

    def __init__(
        self,
        urls: Sequence[str],
        *,
        store: Store,
        hazard_map: NamedMap,
        config: ServiceConfig | None = None,
        sysid: int = 245,
        compid: int = 190,
        workers: int = 2,
        operator: str | None = None,
        render_png: PngRenderer | None = None,
    ) -> None:
        self.store, self.map = store, hazard_map
        self.operator = operator  # the organisation its newly heard vehicles are assigned to
        self.render_png = render_png
        self.config = config or ServiceConfig()
        self.sysid = sysid
        self.solver_pool = ThreadPoolExecutor(workers, thread_name_prefix="prr-solve")
        self.routers = {
            url: LinkRouter(open_endpoint(url, sysid=sysid, compid=compid)) for url in urls
        }
        self.sessions: dict[str, VehicleSession] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(
                target=self._discover, args=(url, router), daemon=True, name=f"discover-{url}"
            )
            for url, router in self.routers.items()
        ]

    def start(self) -> GroundService:
        for thread in self._threads:
            thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        with self._lock:
            sessions = list(self.sessions.values())
        for session in sessions:
            session.stop()
        self.solver_pool.shutdown(wait=True, cancel_futures=True)
        for router in self.routers.values():
            router.close()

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
                self._ensure_session(url, router, message.sysid)
        channel.close()

    def _ensure_session(self, url: str, router: LinkRouter, vehicle_sysid: int) -> None:
        key = f"{url}#{vehicle_sysid}"
        with self._lock:
            if key in self.sessions:
                return
            log.info("vehicle %d heard on %s", vehicle_sysid, url)
            self.sessions[key] = VehicleSession(
                router=router,
                key=key,
                sysid=vehicle_sysid,
                gcs_sysid=self.sysid,
                store=self.store,
                hazard_map=self.map,
                solver_pool=self.solver_pool,
                config=self.config,
                render_png=self.render_png,
            ).start()
            if self.operator is not None:
                assign_vehicle(self.store, self.sessions[key].vehicle_id, self.operator)

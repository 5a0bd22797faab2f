"""Soak: 3 simulators and 1 service for ~2 minutes with real hazards, spoofers and garbage on
127.0.0.1 (bounded rate), reporting memory, response latency and events lost (issue 12).

Run alone with ``python -m pytest tests/soak -s`` to see the figures.
"""

from __future__ import annotations

import os
import random
import threading
import time
from pathlib import Path

import pytest

from prreach_gcs.link import MavlinkEndpoint, wait_for
from prreach_gcs.maps import load_map
from prreach_gcs.service.assessment import AssessmentConfig
from prreach_gcs.service.hazards import HazardConfig
from prreach_gcs.service.server import GroundService, ServiceOptions
from prreach_gcs.service.vehicle import ServiceConfig
from prreach_gcs.store import EventKind, create_store
from tests.service.test_service_sim import (
    MALL_HOME,
    SERVICE_SYSID,
    inject,
    upload_and_wait_for_assessment,
    wait_until,
)

HAZARDS = (("wind", "wind"), ("motor", "rotor"), ("gps", "sensor"))  # one per vehicle
SOAK_S = 90.0  # after every mission is assessed
SPOOF_HZ = 10.0  # per service port: one garbage datagram, one spoofed WIND_COV, one HEARTBEAT
QUAD = {"type": 2, "autopilot": 12, "base_mode": 0, "custom_mode": 0, "system_status": 4,
        "mavlink_version": 3}  # fmt: skip
WIND = {"time_usec": 0, "wind_x": 0.0, "wind_y": 25.0, "wind_z": 0.0, "var_horiz": 0.1,
        "var_vert": 0.1, "wind_alt": 40.0, "horiz_accuracy": 0.5, "vert_accuracy": 0.5}  # fmt: skip


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def spoof(ports: list[int], vehicles: list[int], stop: threading.Event, sent: list[int]) -> None:
    """Garbage, the vehicles' ids from other ports, and strangers' heartbeats, at SPOOF_HZ."""
    rng = random.Random(12)
    links = [MavlinkEndpoint(0, ("127.0.0.1", p), sysid=v, compid=1)
             for p, v in zip(ports, vehicles, strict=True)]  # fmt: skip
    try:
        while not stop.wait(1.0 / SPOOF_HZ):
            for link in links:
                link.send_bytes(os.urandom(rng.randint(1, 300)))
                link.send("WIND_COV", **WIND)
                stranger = link.encode("HEARTBEAT", **QUAD)
                link.send_bytes(stranger[:5] + bytes([rng.randint(100, 250)]) + stranger[6:])
                sent[0] += 3
    finally:
        for link in links:
            link.close()


@pytest.mark.slow
def test_three_vehicles_one_service_under_hazards_spoofers_and_garbage(service_sims, tmp_path):
    sim_list = [service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME)) for _ in HAZARDS]
    urls = [f"udpin:127.0.0.1:{s.ports['gcs_client']}" for s in sim_list]
    store = create_store(f"sqlite:///{tmp_path / 'service.db'}")
    config = ServiceConfig(
        assessment=AssessmentConfig(period_steps=20, horizon=10, solve_gains=True),
        hazards=HazardConfig(wind_threshold_m_s=6.0),
        mission_poll_s=2.0,
    )
    service = GroundService(urls, store=store, hazard_map=load_map("default"), config=config,
                            options=ServiceOptions(sysid=SERVICE_SYSID)).start()  # fmt: skip
    operators = [
        MavlinkEndpoint(
            s.ports["api_client"], ("127.0.0.1", s.ports["api_vehicle"]), sysid=250, compid=190
        )
        for s in sim_list
    ]
    stop, sent = threading.Event(), [0]
    targets = ([s.ports["gcs_client"] for s in sim_list], [1 + s.instance for s in sim_list])
    spoofer = threading.Thread(target=spoof, args=(*targets, stop, sent), daemon=True)
    try:
        for sim, operator in zip(sim_list, operators, strict=True):
            assert wait_for(operator, lambda m: m.name == "HEARTBEAT", 30.0), sim.log_text()
        spoofer.start()
        sessions = [upload_and_wait_for_assessment(s, store, service, o)[1]
                    for s, o in zip(sim_list, operators, strict=True)]  # fmt: skip
        rss = [rss_mb()]
        started = time.monotonic()
        for index, (sim, operator) in enumerate(zip(sim_list, operators, strict=True)):
            inject(HAZARDS[index][0], operator, 1 + sim.instance)
            vehicle_id = sessions[index].vehicle_id
            wait_until(
                lambda v=vehicle_id: store.events(vehicle_id=v, kinds=[EventKind.VERIFIED]),
                60.0,
                f"vehicle {index} answered",
                store,
                sim,
            )
            rss.append(rss_mb())
        threads = threading.active_count()  # every pool has started its (bounded) workers
        while time.monotonic() - started < SOAK_S:
            time.sleep(5.0)
            rss.append(rss_mb())
        latencies, lost = [], 0
        for (_, cause), session in zip(HAZARDS, sessions, strict=True):
            detected = store.events(vehicle_id=session.vehicle_id,
                                    kinds=[EventKind.HAZARD_DETECTED])  # fmt: skip
            verified = store.events(vehicle_id=session.vehicle_id, kinds=[EventKind.VERIFIED])
            assert [e.details["cause"] for e in detected] == [cause], "spoofed causes steer"
            lost += 0 if verified else 1
            latencies += [e.details["since_detection_s"] for e in verified[:1]]
        print(f"\nsoak {time.monotonic() - started:.0f} s, 3 vehicles, {sent[0]} hostile datagrams:"
              f" RSS {rss[0]:.0f} -> peak {max(rss):.0f} -> end {rss[-1]:.0f} MB; first verified"
              f" set {', '.join(f'{x * 1e3:.0f}' for x in latencies)} ms after detection;"
              f" events lost {lost}; threads {threads} -> {threading.active_count()}")  # fmt: skip
        assert lost == 0
        assert len(service.sessions) == 3 and all(s.connected for s in sessions)
        assert max(rss) - rss[0] < 200.0, rss
        # Pools may still start a bounded worker or two; a thread per stranger would be ~150.
        assert threading.active_count() <= threads + 2, "no thread per spoofed vehicle"
    finally:
        stop.set()
        spoofer.join(5.0)
        for operator in operators:
            operator.close()
        service.stop()
        store.dispose()

"""Two ``prreach-gcs serve`` replicas on one PostgreSQL and one simulator: the leaseholder is
killed with SIGKILL mid-flight, the other takes the vehicle and answers the next hazard with
a verified gain set, and no gain set is ever uploaded by both.

Replica A listens on the simulator's GCS link, replica B on its API link (PX4 SITL has both),
so both hear the vehicle; each replica's vehicle row is keyed by its link, the lease by the
vehicle's MAVLink system id.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

from prreach_gcs.link import CommandClient, MavlinkEndpoint, MissionClient, ParamClient, wait_for
from prreach_gcs.mission import load_mission
from prreach_gcs.service.convert import link_items_from_mission
from prreach_gcs.service.lease import lease_holders, vehicle_lease_key
from prreach_gcs.store import EventKind, create_store
from tests.service.test_service_sim import MALL, MALL_HOME, SERVICE_SYSID, wait_until

pytestmark = [pytest.mark.postgres, pytest.mark.slow]

ARM, DO_SET_MODE, INJECT_FAILURE = 400, 176, 420
PX4_AUTO, PX4_AUTO_MISSION = 4, 4
MOTOR_UNIT, FAILURE_WRONG = 101, 4
EVENT_LINE = re.compile(r"^\d\d:\d\d:\d\d\.\d{3} vehicle (\d+) \w+:", re.MULTILINE)  # serve's


def start_assessing_replica(name, sim, port: str, store, url: str, replicas: list):
    """``prreach-gcs serve`` on the simulator's ``port`` (added to ``replicas`` at once),
    once it has assessed the mission; the process and its vehicle row's id."""
    listen = f"udpin:127.0.0.1:{sim.ports[port]}"
    command = [
        sys.executable, "-m", "prreach_gcs.cli", "serve", "--mavlink", listen, "--db", url,
        "--http", "none", "--sysid", str(SERVICE_SYSID), "--threshold", "0.5",
    ]  # fmt: skip
    log = (sim.log_path.parent / f"replica-{name.lower()}.log").open("wb")
    process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
    log.close()
    replicas.append(process)
    key = f"{listen}#{1 + sim.instance}"
    row = wait_until(lambda: vehicle_id(store, key), 120, f"replica {name}'s vehicle", store, sim)
    wait_until(lambda: store.events(vehicle_id=row, kinds=[EventKind.ASSESSED]), 120,
               f"{name}'s assessment", store, sim)  # fmt: skip
    return process, row


def link(sim, client: str, vehicle: str) -> MavlinkEndpoint:
    endpoint = MavlinkEndpoint(
        sim.ports[client], ("127.0.0.1", sim.ports[vehicle]), sysid=250, compid=190
    )
    assert wait_for(endpoint, lambda m: m.name == "HEARTBEAT", 15.0), sim.log_text()
    return endpoint


def test_a_killed_leaseholder_is_replaced_and_the_next_hazard_answered(
    service_sims, postgres_database
):
    sim = service_sims.start(speed=1.0, extra_args=("--home", MALL_HOME))
    vehicle = 1 + sim.instance
    lease = vehicle_lease_key(vehicle)
    database = postgres_database
    store = create_store(database)
    replicas: list[subprocess.Popen] = []
    try:
        # Replica A alone: it takes the lease and assesses; the flight starts; a wind hazard
        # is answered by A.
        operator = link(sim, "api_client", "api_vehicle")
        params = ParamClient(operator, vehicle)
        params.set("SYS_FAILURE_EN", 1, 6)
        MissionClient(operator, vehicle).upload(link_items_from_mission(load_mission(MALL)))
        a, a_id = start_assessing_replica("A", sim, "gcs_client", store, database, replicas)
        wait_until(lambda: holder_pid(store, lease) == a.pid, 10, "A to hold the lease", store)
        assert CommandClient(operator, vehicle, timeout_s=4.0).long(ARM, 1.0).accepted
        assert (
            CommandClient(operator, vehicle)
            .long(DO_SET_MODE, 1.0, PX4_AUTO, PX4_AUTO_MISSION)
            .accepted
        )
        params.set("SIH_WIND_E", 9.0, 9)
        wait_until(lambda: verified(store, a_id, "wind"), 60, "A's verified wind set", store, sim)
        operator.close()

        # Replica B watches from the API link: it assesses but commands nothing.
        b, b_id = start_assessing_replica("B", sim, "api_client", store, database, replicas)
        assert holder_pid(store, lease) == a.pid
        assert not [g for g in store.gain_sets(vehicle_id=b_id) if g.gain_id is not None]
        flight = wait_until(lambda: open_flight(store, b_id), 10, "B to see the flight", store)

        # SIGKILL mid-flight: B takes the vehicle within a few seconds.
        a.send_signal(signal.SIGKILL)
        a.wait(timeout=10)
        killed_s = time.monotonic()
        wait_until(lambda: holder_pid(store, lease) == b.pid, 15, "B to take the lease", store)
        takeover_s = time.monotonic() - killed_s
        print(f"lease taken over {takeover_s:.2f} s after SIGKILL")
        assert takeover_s < 8.0
        wait_until(lambda: events(store, b_id, EventKind.LEASE_TAKEN), 5, "B's lease event", store)
        assert store.flight(flight.id).ended_at is None  # still flying

        # A motor failure after the failover, injected over A's old link, is answered by B.
        operator = link(sim, "gcs_client", "gcs_vehicle")
        injected_id = max(e.id for e in store.events())
        assert (
            CommandClient(operator, vehicle)
            .long(INJECT_FAILURE, MOTOR_UNIT, FAILURE_WRONG, 1)
            .accepted
        )
        answer = wait_until(lambda: verified(store, b_id, "rotor", after_id=injected_id), 60,
                            "B's verified rotor set", store, sim)  # fmt: skip
        assert (
            int(ParamClient(operator, vehicle).get("PRR_GAIN_ID").value)
            == answer.details["gain_id"]
        )
        operator.close()

        # No gain set was ever uploaded by both replicas; B sent none before its lease.
        uploads = [g for g in store.gain_sets() if g.gain_id is not None]
        by_id: dict[int, set[int]] = {}
        for gain_set in uploads:
            by_id.setdefault(gain_set.gain_id, set()).add(gain_set.vehicle_id)
        assert all(len(owners) == 1 for owners in by_id.values()), by_id
        a_ids = {g.gain_id for g in uploads if g.vehicle_id == a_id}
        b_ids = {g.gain_id for g in uploads if g.vehicle_id == b_id}
        assert a_ids and b_ids and max(a_ids) < min(b_ids)
        taken = events(store, b_id, EventKind.LEASE_TAKEN)[0]
        assert all(g.created_at >= taken.wall_time for g in uploads if g.vehicle_id == b_id)

        # Each replica printed the events it recorded, not every event of the database.
        for name, own in (("a", a_id), ("b", b_id)):
            text = (sim.log_path.parent / f"replica-{name}.log").read_text()
            printed = {int(v) for v in EVENT_LINE.findall(text)}
            assert printed == {own}, (name, printed)
    finally:
        for replica in replicas:
            if replica.poll() is None:
                replica.send_signal(signal.SIGTERM)
                try:
                    replica.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    replica.kill()
        store.dispose()
        for log in sorted(sim.log_path.parent.glob("replica-*.log")):
            sys.stdout.write(f"--- {log.name} (tail) ---\n{log.read_text()[-3000:]}\n")


def vehicle_id(store, key: str) -> int | None:
    return next((v.id for v in store.vehicles() if v.key == key), None)


def events(store, vehicle: int, kind: EventKind):
    return store.events(vehicle_id=vehicle, kinds=[kind])


def verified(store, vehicle: int, cause: str, after_id: int | None = None):
    found = [
        e
        for e in store.events(vehicle_id=vehicle, kinds=[EventKind.VERIFIED], after_id=after_id)
        if e.details.get("cause") == cause
    ]
    return found[-1] if found else None


def holder_pid(store, lease: str) -> int | None:
    entry = lease_holders(store).get(lease)
    if entry is None or entry[2] <= 0:  # expired
        return None
    return int(entry[0].split(":")[1])


def open_flight(store, vehicle: int):
    return next((f for f in store.flights(vehicle_id=vehicle) if f.ended_at is None), None)

"""How a rig process configures Fast DDS before rclpy.init: the publication mode and the rig's
profiles. No rclpy here: `rig` reads its --network flag before ROS starts."""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path

PUBLICATION_MODE_ENV = "RMW_FASTRTPS_PUBLICATION_MODE"
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
PROFILES = Path(__file__).with_name("fastdds.xml")
"""The rig's Fast DDS profile: its reliable writers' heartbeat period (the file says why)."""
LOCALHOST_PROFILES = Path(__file__).with_name("fastdds_localhost.xml")
"""PROFILES for a process that joins a graph kept on this host while its loop runs (the `rig`
daemon and the operator commands): it reaches the graph by UDP on 127.0.0.1, without shared
memory. rmw_fastrtps's own LOCALHOST range adds a shared-memory transport, and a graph process's
first message to a participant with a shared-memory port waits for that port's health check, up to
a third of a second, holding every send of the graph process's participant: the loop's publishes
stalled with it (docs/performance.md, "A participant that joins")."""


SHARED_MEMORY = Path("/dev/shm")
LOCKS = Path("/proc/locks")
PORT_BASE, DOMAIN_GAIN = 7400, 250
"""RTPS's well-known ports: domain d's are PORT_BASE + DOMAIN_GAIN·d onwards (Fast DDS's shared-memory
ports are numbered as its UDP ones)."""
UNICAST_OFFSET = 10
"""A domain's participant ports start 10 above its first (below: its multicast ports, shared by every reader)."""
_PORT = re.compile(r"fastrtps_port(\d+)(?:_el)?")


def shared_memory_ports(domain: int) -> tuple[list[int], list[int]]:
    """(left, live): domain ``domain``'s unicast shared-memory ports of Fast DDS without their reader
    (killed: its lock file is there, unlocked, or gone because a writer that found the port dead made
    it afresh) and those in use (the lock file locked)."""
    locked = {fields[fields.index("FLOCK") + 4]  # the locked file, as "major:minor:inode"
              for fields in (line.split() for line in LOCKS.read_text().splitlines()) if "FLOCK" in fields}
    first = PORT_BASE + DOMAIN_GAIN * domain
    ports = {int(m.group(1)) for path in SHARED_MEMORY.glob("fastrtps_port*") if (m := _PORT.fullmatch(path.name))}
    left, live = [], []
    for port in sorted(p for p in ports if first + UNICAST_OFFSET <= p < first + DOMAIN_GAIN):
        try:
            st = (SHARED_MEMORY / f"fastrtps_port{port}_el").stat()
            file = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
        except FileNotFoundError:
            file = None
        (live if file in locked else left).append(port)
    return left, live


def remove_port(port: int) -> None:
    """A shared-memory port's segment, mutex and lock file (as `fastdds shm clean` removes them)."""
    for name in (f"fastrtps_port{port}", f"sem.fastrtps_port{port}_mutex", f"fastrtps_port{port}_el"):
        (SHARED_MEMORY / name).unlink(missing_ok=True)


def shared_memory_usable(domain: int) -> bool:
    """Whether this graph process may use shared memory in ``domain``. A port a killed process left
    is reset by the next participant that takes its number, or made afresh by a writer that found it
    dead, and a running process that had it open can keep writing to the old one (Fast DDS 2.14;
    eProsima/Fast-DDS#5053 and #4728): a node killed and restarted heard nothing, seen in 2 of 8 runs
    of tests/system/test_faults.py. With no port of the domain in use, none is open anywhere: the
    left ones are removed. Else this process reaches the graph by UDP, said in one line, and leaves them."""
    try:
        left, live = shared_memory_ports(domain)
    except OSError:  # no /dev/shm or /proc/locks to read: Fast DDS's own handling then
        return True
    if not left:
        return True
    if not live:
        for port in left:
            remove_port(port)
        return True
    ports = ", ".join(map(str, left))
    print(f"rig: domain {domain} has {len(left)} shared-memory port(s) of a killed process ({ports}) beside a "
          "running graph: this process reaches it by UDP (a port taken over there can lose messages)", file=sys.stderr)
    return False


def _domain() -> int:
    try:
        return int(os.environ.get("ROS_DOMAIN_ID") or 0)
    except ValueError:  # rcl refuses it, with its own message
        return 0


def configure(late_joiner: bool = False) -> None:
    """Fast DDS sends each sample from the publishing thread (the executor's, at the loop's
    priority) instead of handing it to its asynchronous writer thread, which rmw_fastrtps uses by
    default; and the rig's profile. With the discovery range LOCALHOST (or a process that started
    this one kept its graph on this host): LOCALHOST_PROFILES for a ``late_joiner``, which tells
    rmw_fastrtps the range SUBNET, the profile keeping discovery on this host; PROFILES with
    rmw_fastrtps's LOCALHOST range otherwise (shared memory between the graph's processes, which
    carry the loop's messages; a graph process takes LOCALHOST_PROFILES too while shared memory is
    not usable, :func:`shared_memory_usable`). A user's own RMW_FASTRTPS_PUBLICATION_MODE is kept,
    and a profile of their own with the range as they set it."""
    os.environ.setdefault(PUBLICATION_MODE_ENV, "SYNCHRONOUS")
    chosen = os.environ.get(PROFILES_ENV)
    if chosen not in (None, str(PROFILES), str(LOCALHOST_PROFILES)):
        return
    localhost = os.environ.get(RANGE_ENV) == "LOCALHOST" or chosen == str(LOCALHOST_PROFILES)
    over_udp = localhost and (late_joiner or not shared_memory_usable(_domain()))
    os.environ[PROFILES_ENV] = str(LOCALHOST_PROFILES if over_udp else PROFILES)
    if localhost:
        os.environ[RANGE_ENV] = "SUBNET" if over_udp else "LOCALHOST"


def open_to_network() -> None:
    """The graph may be discovered from other machines: the localhost profile a process that
    started this one chose (configure) is dropped, with the range it set."""
    if os.environ.get(PROFILES_ENV) == str(LOCALHOST_PROFILES):
        del os.environ[PROFILES_ENV]
        os.environ.pop(RANGE_ENV, None)

"""How a rig process configures Fast DDS before rclpy.init: the publication mode and the rig's
profiles. No rclpy here: `rig` reads its --network flag before ROS starts."""
from __future__ import annotations

import os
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


def configure(late_joiner: bool = False) -> None:
    """Fast DDS sends each sample from the publishing thread (the executor's, at the loop's
    priority) instead of handing it to its asynchronous writer thread, which rmw_fastrtps uses by
    default; and the rig's profile. With the discovery range LOCALHOST (or a process that started
    this one kept its graph on this host): LOCALHOST_PROFILES for a ``late_joiner``, which tells
    rmw_fastrtps the range SUBNET, the profile keeping discovery on this host; PROFILES with
    rmw_fastrtps's LOCALHOST range otherwise (shared memory between the graph's processes, which
    carry the loop's messages). A user's own RMW_FASTRTPS_PUBLICATION_MODE is kept, and a
    profile of their own with the range as they set it."""
    os.environ.setdefault(PUBLICATION_MODE_ENV, "SYNCHRONOUS")
    chosen = os.environ.get(PROFILES_ENV)
    if chosen not in (None, str(PROFILES), str(LOCALHOST_PROFILES)):
        return
    localhost = os.environ.get(RANGE_ENV) == "LOCALHOST" or chosen == str(LOCALHOST_PROFILES)
    over_udp = localhost and late_joiner
    os.environ[PROFILES_ENV] = str(LOCALHOST_PROFILES if over_udp else PROFILES)
    if localhost:
        os.environ[RANGE_ENV] = "SUBNET" if over_udp else "LOCALHOST"


def open_to_network() -> None:
    """The graph may be discovered from other machines: the localhost profile a process that
    started this one chose (configure) is dropped, with the range it set."""
    if os.environ.get(PROFILES_ENV) == str(LOCALHOST_PROFILES):
        del os.environ[PROFILES_ENV]
        os.environ.pop(RANGE_ENV, None)

"""rig's daemon (aofc_rig.operate.daemon) and what the operator commands say of nodes that are not
there: every call sees every loop node, a node that stops is STALE and then GONE in `rig diag`,
and a loop node never discovered is named as missing. The loop's four executables run by hand,
in a domain of their own, so that the daemon these tests start and stop is theirs alone."""
import os
import signal
import subprocess

import domains
import pytest

from rig_common import nodes
from support import BIN, Processes, run_process, wait_for

LOOP = ["/" + name for name in nodes.LOOP_NODES]
ENV = {**os.environ, "ROS_DOMAIN_ID": domains.spare(2)}


def rig(*args: str):
    return run_process([str(BIN / "rig"), *args], 60.0, env=ENV)


def diag_levels() -> dict[str, str]:
    """Each row's level in one `rig diag --once`, by the node the row is about."""
    header, *lines = rig("diag", "--once").stdout.splitlines() or [""]
    level = header.find("LEVEL")
    return {"/" + line.split(":")[0].split()[0].lstrip("/"): line[level:].split()[0] for line in lines}


@pytest.fixture(scope="module")
def loop():
    """The four loop nodes, realtime with default parameters; the controller's process by name."""
    procs = Processes()
    try:
        started = {name: procs.start([str(BIN / name.lstrip("/"))], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, env=ENV) for name in LOOP}
        yield procs, started
    finally:
        procs.end_all()
        rig("daemon", "stop")


def test_the_daemon_starts_on_first_use_and_stops(loop):
    rig("daemon", "stop")
    assert rig("daemon", "status").returncode == 1
    first = rig("node", "list")
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == sorted(LOOP), first.stdout  # the first call sees the whole graph
    status = rig("daemon", "status")
    assert status.returncode == 0 and status.stdout.startswith("rig daemon: pid "), status
    for _ in range(5):  # the daemon's session answers each later call
        again = rig("node", "list")
        assert (again.returncode, again.stdout.split()) == (0, sorted(LOOP)), again.stderr
    own = rig("node", "list", "--no-daemon")
    assert (own.returncode, own.stdout.split()) == (0, sorted(LOOP)), own.stderr
    assert rig("daemon", "stop").stdout.startswith("rig daemon: pid ")
    assert rig("daemon", "status").returncode == 1


def test_a_node_that_stops_is_stale_then_gone_and_a_new_daemon_names_it_missing(loop):
    procs, started = loop
    assert set(wait_for(lambda: (levels := diag_levels()).keys() >= set(LOOP) and levels,
                        "a row for every loop node")) >= set(LOOP)
    controller = started["/aofc_node"]
    controller.send_signal(signal.SIGSTOP)  # its statuses stop; its participant is still in the graph
    wait_for(lambda: diag_levels().get("/aofc_node") == "STALE", "the stopped controller's row STALE")
    controller.send_signal(signal.SIGINT)
    controller.send_signal(signal.SIGCONT)
    assert controller.wait(timeout=20) == 0  # one Ctrl-C: a second, during its shutdown, would kill it
    procs.end(controller)
    wait_for(lambda: diag_levels().get("/aofc_node") == "GONE", "the ended controller's row GONE")
    listed = rig("node", "list")
    assert (listed.returncode, listed.stdout.split()) == (1, sorted(set(LOOP) - {"/aofc_node"}))
    assert "rig node: gone: /aofc_node (left the graph " in listed.stderr, listed.stderr
    rig("daemon", "stop")
    fresh = rig("node", "list", "--timeout", "4")
    assert fresh.returncode == 1
    assert "rig node: missing: /aofc_node (a loop node of the rig, not discovered in 4 s)" in fresh.stderr
    assert diag_levels()["/aofc_node"] == "MISSING"

"""A realtime loop node's parameter services served by its parameter host (rig_common.parameter_host):
the same node with `-p parameter_host:=false` serves its own, and answers every read and set alike; the
node's process serves none of them; an accepted set takes effect in the node and is announced in its
name; the host ends with the node, and a node whose host ended serves its parameters itself."""
import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from rig_common.param_client import ParameterClient
from rig_common.parameter_host import SERVICES
from support import descendants, running, wait_for

BIN = Path(sys.executable).parent
SETS = [{"gamma_m": "0.75"}, {"gamma_m": "-5"}, {"gamma_m": "nothing"}, {"mode": "lockstep"}, {"c_zero": "5.0"},
        {"no_such": "1"}, {"gamma_m": "1.5", "c_zero": "5.0"}]
"""Accepted; out of range; not a number; read-only; refused by the design; not declared; two at once, one refused."""


def start(processes, tmp_path: Path, name: str, *parameters: str) -> subprocess.Popen:
    """aofc_node alone in realtime, as ``name``: it serves its parameters while it waits for its loop."""
    args = [str(BIN / "aofc_node"), "--ros-args", "-r", f"__node:={name}", "-p", "mode:=realtime",
            "-p", "startup_timeout_s:=3600.0"]
    for parameter in parameters:
        args += ["-p", parameter]
    return processes.start(args, stderr=(tmp_path / f"{name}.log").open("w"), stdout=subprocess.DEVNULL)


@pytest.fixture
def client(ros):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node("_test_parameter_host", start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    clients = []

    def make(target: str) -> ParameterClient:
        clients.append(ParameterClient(node, executor, target, timeout_s=60.0))
        clients[-1].wait()
        return clients[-1]
    make.node = node
    make.executor = executor
    yield make
    executor.remove_node(node)
    node.destroy_node()


def same_but_the_switch(hosted: dict, own: dict) -> bool:
    """Two nodes' values alike but ``parameter_host``, which tells them apart."""
    assert hosted.pop("parameter_host").bool_value and not own.pop("parameter_host").bool_value
    return hosted == own


def served(node, full: str) -> set[str]:
    """The service names a node serves (none before it is discovered)."""
    from rclpy.node import NodeNameNonExistentError

    namespace, _, name = full.rpartition("/")
    try:
        return {service for service, _ in node.get_service_names_and_types_by_node(name, namespace or "/")}
    except NodeNameNonExistentError:
        return set()


def test_the_host_answers_every_read_and_set_as_the_node_would_and_the_node_serves_none(processes, tmp_path, client):
    hosted, own = start(processes, tmp_path, "hosted"), start(processes, tmp_path, "own", "parameter_host:=false")
    hosted_client, own_client = client("/hosted"), client("/own")
    names = own_client.names()
    assert hosted_client.names() == names and "gamma_m" in names
    assert hosted_client.describe(names) == own_client.describe(names)
    assert same_but_the_switch(hosted_client.get(names), own_client.get(names))

    wait_for(lambda: served(client.node, "/_hosted_parameters") >= {f"/hosted/{s}" for s in SERVICES},
             "the host's services in the graph")
    # discovered: the node keeps its type description service
    wait_for(lambda: "/hosted/get_type_description" in served(client.node, "/hosted"), "the node's own services")
    assert not served(client.node, "/hosted") & {f"/hosted/{s}" for s in SERVICES}
    assert served(client.node, "/own") >= {f"/own/{s}" for s in SERVICES}
    hosts = descendants(hosted.pid, "rig_common.parameter_host")
    assert len(hosts) == 1 and not descendants(own.pid, "rig_common.parameter_host")

    for values in SETS:
        hosted_result, own_result = hosted_client.set(values), own_client.set(values)
        assert [dataclasses.replace(r, reason=r.reason.replace("/hosted", "/own")) for r in hosted_result] == \
            own_result, values
    assert same_but_the_switch(hosted_client.get(names), own_client.get(names))
    # rclpy's own use_sim_time would switch the node's clock, which its host cannot do: refused there
    assert hosted_client.set({"use_sim_time": "true"})[0].reason == "use_sim_time cannot change while the loop runs"

    processes.end(hosted)
    assert wait_for(lambda: not any(running(pid, t) for pid, t in hosts.items()), "the host to end with its node")
    processes.end(own)
    for name in ("hosted", "own"):
        log = (tmp_path / f"{name}.log").read_text()
        assert log.count("parameter gamma_m: 0.5 -> 0.75 (before the first sample)") == 1, log
        assert "Traceback" not in log


def test_an_accepted_set_is_announced_in_the_node_s_name(processes, tmp_path, client):
    from rcl_interfaces.msg import ParameterEvent

    from rig_common.runtime import spin_until

    events = []
    client.node.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    start(processes, tmp_path, "hosted")
    hosted = client("/hosted")
    assert [r.successful for r in hosted.set({"gamma_m": "0.75", "c_gain": "0.7"})] == [True, True]
    assert spin_until(client.executor, lambda: any(e.node == "/hosted" and e.changed_parameters for e in events), 30)
    changed = [e for e in events if e.node == "/hosted" and e.changed_parameters]
    assert len(changed) == 2, changed
    assert {p.name: p.value.double_value for e in changed for p in e.changed_parameters} == \
        {"gamma_m": 0.75, "c_gain": 0.7}
    assert not [e for e in events if e.node.startswith("/_hosted")]


def test_a_node_whose_host_ended_serves_its_parameters_itself(processes, tmp_path, client):
    hosted = start(processes, tmp_path, "hosted")
    assert client("/hosted").get(["gamma_m"])
    (host,) = descendants(hosted.pid, "rig_common.parameter_host")
    os.kill(host, signal.SIGKILL)
    wait_for(lambda: served(client.node, "/hosted") >= {f"/hosted/{s}" for s in SERVICES},
             "the node's own parameter services")
    assert [r.successful for r in client("/hosted").set({"gamma_m": "0.75"})] == [True]
    assert client("/hosted").get(["gamma_m"])["gamma_m"].double_value == 0.75
    processes.end(hosted)
    log = (tmp_path / "hosted.log").read_text()
    assert "serving its parameters itself: its parameter host" in log and "ended (exit status -9)" in log, log

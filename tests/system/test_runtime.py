"""How a node process is scheduled: SCHED_FIFO for its threads but Fast DDS's asynchronous
writer thread, its side threads just below the loop's priority on any CPU, and synchronous
publication unless the user chose otherwise."""
import json
import os
import subprocess
import sys

import pytest

PROBE = """
import json, os, threading, rclpy
from std_msgs.msg import String
from rig_common.runtime import configure_dds, keep_off_the_loop, use_realtime_priority
configure_dds()
rclpy.init(args=[])
node = rclpy.create_node("scheduling_probe")
node.create_publisher(String, "probe", 10).publish(String(data="up"))
side, release = {}, threading.Event()
def side_thread(key):
    keep_off_the_loop()
    release.wait()
    side[key] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, sorted(os.sched_getaffinity(0)))
os.sched_setaffinity(0, {0})
early = threading.Thread(target=side_thread, args=("before",))
early.start()
granted = use_realtime_priority(2, node.get_name())
late = threading.Thread(target=side_thread, args=("after",))
late.start()
release.set()
early.join(), late.join()
threads = {}
for tid in os.listdir("/proc/self/task"):
    try:
        with open(f"/proc/self/task/{tid}/comm") as comm:
            threads[comm.read().strip() + ":" + tid] = os.sched_getscheduler(int(tid))
    except (FileNotFoundError, ProcessLookupError):  # a thread that has just ended (the side threads)
        pass
print(json.dumps({"granted": granted, "main": os.sched_getscheduler(0), "threads": threads, "side": side,
                  "mode": os.environ["RMW_FASTRTPS_PUBLICATION_MODE"]}))
node.destroy_node()
rclpy.shutdown()
"""


def _probe(**env) -> dict:
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60,
                          env={**os.environ, **env})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_the_loop_threads_run_fifo_but_the_dds_writer_thread_stays_normal():
    seen = _probe()
    if not seen["granted"]:
        pytest.skip("this host refuses SCHED_FIFO")
    policies = {name.split(":")[0]: policy for name, policy in seen["threads"].items()}
    assert seen["main"] == os.SCHED_FIFO
    assert policies["dds.asyn.0.0"] == os.SCHED_OTHER
    receivers = [policy for name, policy in policies.items() if name.startswith(("dds.shm.", "dds.udp."))]
    assert receivers and all(policy == os.SCHED_FIFO for policy in receivers)
    assert seen["mode"] == "SYNCHRONOUS"


def test_side_threads_run_just_below_the_loop_on_any_cpu():
    """Made before the process turned real-time or after, from a thread pinned to one CPU."""
    seen = _probe()
    if not seen["granted"]:
        pytest.skip("this host refuses SCHED_FIFO")
    every_cpu = sorted(os.sched_getaffinity(0))
    assert seen["side"] == {"before": [os.SCHED_FIFO, 1, every_cpu], "after": [os.SCHED_FIFO, 1, every_cpu]}


def test_a_users_publication_mode_is_kept():
    assert _probe(RMW_FASTRTPS_PUBLICATION_MODE="ASYNCHRONOUS")["mode"] == "ASYNCHRONOUS"



TRANSPORTS = """
import json, sys, rclpy
from rig_common.runtime import configure_dds
configure_dds(late_joiner=LATE_JOINER)
rclpy.init(args=[])
node = rclpy.create_node("transport_probe")
print(json.dumps("/dev/shm/fastrtps_" in open("/proc/self/maps").read()))
node.destroy_node()
rclpy.shutdown()
"""
LATE_JOINER_PEER = """
import rclpy
from std_msgs.msg import String
from rig_common.runtime import configure_dds
configure_dds(late_joiner=True)
rclpy.init(args=[])
node = rclpy.create_node("late_joiner")
answer = node.create_publisher(String, "late_answer", 10)
node.create_subscription(String, "late_ask", lambda asked: answer.publish(String(data="heard " + asked.data)), 10)
rclpy.spin(node)
"""


def _on_this_host() -> dict[str, str]:
    """A `rig` command's environment: the graph on this host, the profile left to configure_dds."""
    from rig_common import dds

    env = {k: v for k, v in os.environ.items() if k != dds.PROFILES_ENV}
    return {**env, dds.RANGE_ENV: "LOCALHOST"}


def test_on_this_host_a_late_joiner_maps_no_shared_memory_and_a_graph_process_does():
    def shared_memory(late_joiner: bool) -> bool:
        done = subprocess.run([sys.executable, "-c", f"LATE_JOINER = {late_joiner}\n" + TRANSPORTS],
                              capture_output=True, text=True, timeout=60, env=_on_this_host())
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    assert shared_memory(False) and not shared_memory(True)


def test_a_graph_process_and_a_late_joiner_on_this_host_hear_each_other(ros, processes):
    from rclpy.node import Node
    from std_msgs.msg import String

    from rig_common.runtime import make_executor, spin_until

    peer = processes.start([sys.executable, "-c", LATE_JOINER_PEER], env=_on_this_host())
    node = Node("graph_side")
    heard = []
    node.create_subscription(String, "late_answer", lambda answer: heard.append(answer.data), 10)
    ask = node.create_publisher(String, "late_ask", 10)
    node.create_timer(0.05, lambda: ask.publish(String(data="graph")))
    executor = make_executor()
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: bool(heard), 60.0), "the late joiner never answered"
        assert heard[0] == "heard graph"
    finally:
        executor.remove_node(node)
        node.destroy_node()
    assert peer.poll() is None  # still serving: it was the one that answered

"""How a node process is scheduled: SCHED_FIFO for its threads but Fast DDS's asynchronous
writer thread, and synchronous publication unless the user chose otherwise."""
import json
import os
import subprocess
import sys

import pytest

PROBE = """
import json, os, rclpy
from std_msgs.msg import String
from rig_common.runtime import configure_dds, use_realtime_priority
configure_dds()
rclpy.init(args=[])
node = rclpy.create_node("scheduling_probe")
node.create_publisher(String, "probe", 10).publish(String(data="up"))
granted = use_realtime_priority(1, node.get_name())
threads = {}
for tid in os.listdir("/proc/self/task"):
    with open(f"/proc/self/task/{tid}/comm") as comm:
        threads[comm.read().strip() + ":" + tid] = os.sched_getscheduler(int(tid))
print(json.dumps({"granted": granted, "main": os.sched_getscheduler(0), "threads": threads,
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


def test_a_users_publication_mode_is_kept():
    assert _probe(RMW_FASTRTPS_PUBLICATION_MODE="ASYNCHRONOUS")["mode"] == "ASYNCHRONOUS"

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

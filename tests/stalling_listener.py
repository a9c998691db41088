"""A listener for tests/system/test_bag_processes.py and test_graph_processes.py: subscribes to
TOPIC with the recorder's QoS, prints "mark" when it has MARK messages (or, MARK given as "2.5s",
at its first message stamped 2.5 s or later) and, at the end (COUNT messages, or TIMEOUT s), one
line "<messages> <first stamp>" (the first message's stamp [ns]). It takes no message-lost event:
rmw_fastrtps 8.4.3 can deadlock a reader that takes one while DDS reports a loss (docs/bags.md,
"Nothing lost"); what a test asks of its messages, it counts. After the mark it is stopped whole (SIGSTOP), its DDS
threads too: by the test, or, given STALL [s], by a shell it starts, for that long (a test whose
own process holds the GIL in a wait cannot time the stall itself)."""
import os
import subprocess
import sys

import rclpy
from sensor_msgs.msg import JointState

from rig_bag.recorder_node import source_time_ns
from rig_common import runtime, topics

TOPIC, COUNT, TIMEOUT = sys.argv[1], int(sys.argv[2]), float(sys.argv[4])
MARK_NS = round(float(sys.argv[3][:-1]) * 1e9) if sys.argv[3].endswith("s") else None
MARK = None if MARK_NS is not None else int(sys.argv[3])
STALL = float(sys.argv[5]) if len(sys.argv) > 5 else None

rclpy.init()
node = rclpy.create_node("stalling_listener")
got, marked = [], []


def on_message(raw: bytes) -> None:
    got.append(raw)
    if not marked and (len(got) == MARK or (MARK_NS is not None and source_time_ns(raw) >= MARK_NS)):
        marked.append(True)
        print("mark", flush=True)
        if STALL is not None:
            pid = os.getpid()
            subprocess.Popen(["sh", "-c", f"kill -STOP {pid}; sleep {STALL}; kill -CONT {pid}"])


node.create_subscription(JointState, TOPIC, on_message, topics.RECORDER_QOS, raw=True)
executor = runtime.make_executor()
executor.add_node(node)
runtime.spin_until(executor, lambda: len(got) >= COUNT, TIMEOUT)
print(len(got), source_time_ns(got[0]) if got else -1, flush=True)
executor.remove_node(node)
node.destroy_node()
executor.shutdown()
rclpy.try_shutdown()

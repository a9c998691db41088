"""A listener for tests/system/test_bag_processes.py: subscribes to TOPIC with the recorder's QoS,
prints "mark" when it has MARK messages and, at the end (COUNT messages, or TIMEOUT s), one line
"<messages> <lost>" (lost: what DDS reported lost to it). The test stops this process (SIGSTOP)
after the mark: a reader that stalls whole, its DDS threads too."""
import sys

import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from sensor_msgs.msg import JointState

from rig_common import runtime, topics

TOPIC, COUNT, MARK, TIMEOUT = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])

rclpy.init()
node = rclpy.create_node("stalling_listener")
got, lost = [], [0]


def on_message(raw: bytes) -> None:
    got.append(raw)
    if len(got) == MARK:
        print("mark", flush=True)


def on_lost(info) -> None:
    lost[0] = info.total_count


node.create_subscription(JointState, TOPIC, on_message, topics.RECORDER_QOS, raw=True,
                         event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost))
executor = runtime.make_executor()
executor.add_node(node)
runtime.spin_until(executor, lambda: len(got) >= COUNT, TIMEOUT)
print(len(got), lost[0], flush=True)
executor.remove_node(node)
node.destroy_node()
executor.shutdown()
rclpy.try_shutdown()

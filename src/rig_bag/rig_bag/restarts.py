"""Which nodes restarted during a bag. A rig node's /diagnostics status names its process
(rig_common.diagnostics.PROCESS_KEY), so another process under the same status name is a new
process of it: a node killed and started again, its state afresh. In a bag of statuses without
that value, a sample count (from the process's start, rig_common.health) below the one the
previous status gave tells it, which misses a restart whose first count is not yet below the
last one heard from the old process (seen under load). (Its parameter declarations,
rig_bag.parameter_log, can be missed: the recorder hears a new process's only once their
endpoints have matched.) Nodes are told apart by their statuses' names, which do not hold their
namespace."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message

from rig_common import topics
from rig_common.diagnostics import PROCESS_KEY

from .reader import BagInfo, iter_messages


def restarts(info: BagInfo) -> dict[str, list[float]]:
    """Per node that restarted during the bag (its name as its statuses give it), the log time of
    the first status of each new process [s from the bag's start]."""
    name = "/" + topics.DIAGNOSTICS.name.lstrip("/")
    if name not in {t.name for t in info.topics}:
        return {}
    last: dict[str, tuple[str, int]] = {}
    found: dict[str, list[float]] = {}
    for _, _, message in iter_messages(info, topics=[name]):
        for status in deserialize_message(message.data, DiagnosticArray).status:
            values = {kv.key: kv.value for kv in status.values}
            samples = values.get("samples", "")
            if not samples.isdigit():
                continue
            node, process = status.name.partition(":")[0], values.get(PROCESS_KEY, "")
            if node in last:
                was_process, was_samples = last[node]
                another = process != was_process if process and was_process else int(samples) < was_samples
                if another:
                    found.setdefault(node, []).append((message.log_time - info.start_ns) / 1e9)
            last[node] = (process, int(samples))
    return found


def line(found: dict[str, list[float]]) -> str | None:
    """One line naming each node of :func:`restarts` and when; None if none restarted."""
    said = [f"{node} at t = {', '.join(f'{t:.3f}' for t in times)} s"
            for node, times in sorted(found.items())]
    return f"restarted during the bag: {'; '.join(said)} (a new process: its state started afresh)" if said else None

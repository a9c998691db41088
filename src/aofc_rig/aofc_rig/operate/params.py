"""`rig param` and `rig diag`: a running graph's parameters as `ros2 param` gives them, and its
nodes' /diagnostics as a table, as rqt_runtime_monitor shows them."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from aofc_rig.operate.session import OBSERVER_QOS, OperateError, Print, Session
from rig_common import topics
from rig_common.health import LEVEL_NAMES
from rig_common.param_client import TYPE_NAMES, ParameterClient, python_value
from rig_common.params_file import PARAMETERS_KEY

STALE_S = 3.0
"""A node whose last status is older than this is shown STALE (its statuses come at 1 Hz)."""
DIAG_COLUMNS = ("node", "level", "rate_hz", "latency_p99_ms", "misses", "message")


def _client(terminal: Session, node: str) -> ParameterClient:
    client = ParameterClient(terminal.node, terminal.executor, terminal.find_node(node), terminal.timeout_s)
    client.wait()
    return client


# -- rig param
def param_list(terminal: Session, node: str | None) -> list[str]:
    lines = []
    for name in [node] if node else terminal.nodes():
        client = _client(terminal, name)
        if node is None:
            lines.append(client.target + ":")
        lines.extend(f"  {parameter}" for parameter in client.names())
    return lines


def param_get(terminal: Session, node: str, name: str) -> str:
    value = _client(terminal, node).get([name]).get(name)
    if value is None:
        raise OperateError(f"Parameter not set: {name} is not declared by {node}")
    return f"{TYPE_NAMES[value.type]} value is: {python_value(value)}"


def param_set(terminal: Session, node: str, name: str, text: str) -> tuple[bool, str]:
    """The node's verdict: (True, "Set parameter successful") or (False, "Setting parameter failed: …")."""
    result = _client(terminal, node).set({name: text})[0]
    if result.successful:
        return True, "Set parameter successful"
    return False, "Setting parameter failed" + (f": {result.reason}" if result.reason else "")


def param_dump(terminal: Session, node: str) -> str:
    """The node's parameters as a params file our nodes (and any rclpy/rclcpp node) load."""
    client = _client(terminal, node)
    return yaml.safe_dump({client.target: {PARAMETERS_KEY: client.values()}}, sort_keys=False)


# -- rig diag
@dataclass
class Seen:
    status: DiagnosticStatus
    at: float


def diag_row(seen: Seen, now: float) -> dict[str, str]:
    """One node's line of the table from its latest status (NaN figures shown as -)."""
    values = {kv.key: kv.value for kv in seen.status.values}

    def figure(key: str) -> float | None:
        try:
            value = float(values[key])
        except (KeyError, ValueError):
            return None
        return value if math.isfinite(value) else None

    def number(key: str, scale: float = 1.0, fmt: str = "{:.0f}") -> str:
        value = figure(key)
        return "-" if value is None else fmt.format(value * scale)

    level = "STALE" if now - seen.at > STALE_S else LEVEL_NAMES.get(seen.status.level[0], "?")
    misses = values.get("deadline_misses", "-")
    if "deadline_miss_fraction" in values and misses != "-":
        misses += f" ({number('deadline_miss_fraction', 100.0, '{:.2f}')}%)"
    return {"node": seen.status.name, "level": level,
            "rate_hz": number("rate_hz"),
            "latency_p99_ms": number("latency_p99_us", 1e-3, "{:.2f}"), "misses": misses,
            "message": seen.status.message}


def diag_table(rows: list[dict[str, str]]) -> list[str]:
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) for c in DIAG_COLUMNS}
    line = "  ".join
    return [line(c.upper().ljust(widths[c]) for c in DIAG_COLUMNS).rstrip()] + [
        line(r[c].ljust(widths[c]) for c in DIAG_COLUMNS).rstrip() for r in rows]


def diag(terminal: Session, once: bool, out: Print) -> int:
    """The table of every node's latest status: refreshed each second until Ctrl-C, or once after
    ``spin_time_s`` of discovery and a status from each publisher of /diagnostics found (they come
    at 1 Hz; up to ``timeout_s``). Exit status: 0 when every node is OK, 1 when one is not (WARN,
    ERROR, STALE) or no status came."""
    latest: dict[str, Seen] = {}

    def take(array: DiagnosticArray) -> None:
        for status in array.status:
            latest[status.name] = Seen(status, time.monotonic())

    terminal.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, take, OBSERVER_QOS)
    terminal.discover()
    terminal.wait_for(lambda: len(latest) >= terminal.node.count_publishers(topics.DIAGNOSTICS.name),
                      terminal.timeout_s)  # a status from every publisher found
    try:
        while True:
            rows = [diag_row(seen, time.monotonic()) for _, seen in sorted(latest.items())]
            if not once:
                out("\033[H\033[2J" + time.strftime("%H:%M:%S"))
            out("\n".join(diag_table(rows)) if rows else
                f"no status on {topics.DIAGNOSTICS.name} within {terminal.spin_time_s:g} s")
            if once:
                return 0 if rows and all(r["level"] == "OK" for r in rows) else 1
            terminal.spin_for(1.0)
    except KeyboardInterrupt:
        return 0

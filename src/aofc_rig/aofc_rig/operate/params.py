"""`rig param` and `rig diag`: a running graph's parameters as `ros2 param` gives them, and its
nodes' /diagnostics as a table, as rqt_runtime_monitor shows them."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from aofc_rig.operate.session import FORGET_S, OBSERVER_QOS, OperateError, Print, Session
from rig_common import topics
from rig_common.health import LEVEL_NAMES
from rig_common.nodes import KNOWN_NODES
from rig_common.param_client import TYPE_NAMES, ParameterClient, base_name, python_value
from rig_common.params_file import PARAMETERS_KEY

STALE_S = 3.0
"""A node whose last status is older than this is shown STALE (its statuses come at 1 Hz)."""
DIAG_COLUMNS = ("node", "level", "rate_hz", "latency_p99_ms", "misses", "message")


def _client(terminal: Session, node: str) -> ParameterClient:
    """The session's client of the node's parameter services, made once (rclpy cannot destroy
    one, and a daemon's session serves many commands)."""
    target = terminal.find_node(node)
    client = terminal.parameter_clients.get(target)
    if client is None:
        client = terminal.parameter_clients[target] = ParameterClient(terminal.node, terminal.executor, target)
    client.timeout_s = terminal.timeout_s
    client.wait()
    return client


# -- rig param
def param_list(terminal: Session, node: str | None) -> tuple[list[str], list[str]]:
    """The parameters of ``node``, or of every node once the graph is discovered (and the nodes
    expected and not found)."""
    nodes, absent = ([node], []) if node else terminal.discover()
    lines = []
    for name in nodes:
        client = _client(terminal, name)
        if node is None:
            lines.append(client.target + ":")
        lines.extend(f"  {parameter}" for parameter in client.names())
    return lines, absent


def param_get(terminal: Session, node: str, name: str) -> str:
    value = _client(terminal, node).get([name]).get(name)
    if value is None:
        raise OperateError(f"Parameter not set: {name} is not declared by {node}")
    return f"{TYPE_NAMES[value.type]} value is: {python_value(value)}"


def param_set(terminal: Session, node: str, texts: dict[str, str]) -> list[tuple[bool, str]]:
    """The node's verdict on each parameter, in one request: (True, "Set parameter successful")
    or (False, "Setting parameter failed: …"), naming the parameter when there are several."""
    results = _client(terminal, node).set(texts)
    named = len(results) > 1
    return [(r.successful, f"{'Set' if r.successful else 'Setting'} parameter{f' {r.name}' if named else ''} "
                           f"{'successful' if r.successful else 'failed'}{f': {r.reason}' if r.reason else ''}")
            for r in results]


def param_dump(terminal: Session, node: str) -> str:
    """The node's parameters as a params file our nodes (and any rclpy/rclcpp node) load."""
    client = _client(terminal, node)
    return yaml.safe_dump({client.target: {PARAMETERS_KEY: client.values()}}, sort_keys=False)


# -- rig diag
@dataclass
class Seen:
    status: DiagnosticStatus
    at: float


def status_node(status_name: str) -> str:
    """The node a status is about: our nodes name theirs `<node>: <role>`."""
    return status_name.partition(":")[0]


def watch(terminal: Session) -> dict[str, Seen]:
    """The session's latest status of each name on /diagnostics, subscribed on the first call."""
    if terminal.statuses is None:
        latest: dict[str, Seen] = {}

        def take(array: DiagnosticArray) -> None:
            for status in array.status:
                latest[status.name] = Seen(status, time.monotonic())

        terminal.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, take, OBSERVER_QOS)
        terminal.statuses = latest
    return terminal.statuses


def diag_row(seen: Seen, now: float, in_graph: bool) -> dict[str, str]:
    """One node's line of the table from its latest status (NaN figures shown as -): GONE once its
    node has left the graph, STALE while its statuses have stopped."""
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

    age = now - seen.at
    level = ("GONE" if not in_graph else "STALE" if age > STALE_S
             else LEVEL_NAMES.get(seen.status.level[0], "?"))
    misses = values.get("deadline_misses", "-")
    if "deadline_miss_fraction" in values and misses != "-":
        misses += f" ({number('deadline_miss_fraction', 100.0, '{:.2f}')}%)"
    message = seen.status.message if level not in ("GONE", "STALE") else f"last status {age:.0f} s ago"
    if values.get("watchdog_trips", "0") != "0":  # the amplifier's, also once it has cleared
        message += f"; watchdog trips {values['watchdog_trips']}"
    return {"node": seen.status.name, "level": level, "rate_hz": number("rate_hz"),
            "latency_p99_ms": number("latency_p99_us", 1e-3, "{:.2f}"), "misses": misses, "message": message}


def silent_row(node: str, in_graph: bool, waited_s: float) -> dict[str, str]:
    """The line of one of our nodes that sent no status: not discovered (MISSING), or silent (STALE)."""
    return {"node": node, "level": "STALE" if in_graph else "MISSING", "rate_hz": "-", "latency_p99_ms": "-",
            "misses": "-", "message": f"{'no status' if in_graph else 'not discovered'} in {waited_s:g} s"}


def diag_rows(terminal: Session) -> list[dict[str, str]]:
    """A row for every status seen and for every node of ours the session expects: each status
    waited for (they come at 1 Hz) up to ``timeout_s``; none left out silently."""
    latest = watch(terminal)
    visible, _ = terminal.discover()
    ours = [name for name in visible if base_name(name) in KNOWN_NODES]
    terminal.wait_for(lambda: {base_name(n) for n in ours} <= {status_node(s) for s in latest}, terminal.timeout_s)
    now, present = time.monotonic(), {base_name(name) for name in terminal.refresh()}
    for name, seen in list(latest.items()):
        if status_node(name) not in present and now - seen.at > FORGET_S:
            del latest[name]
    rows = [diag_row(seen, now, status_node(name) in present) for name, seen in sorted(latest.items())]
    reported = {status_node(name) for name in latest}
    expected = sorted(n for n in terminal.memory.expected() if base_name(n) in KNOWN_NODES)
    rows += [silent_row(name, base_name(name) in present, terminal.timeout_s)
             for name in expected if base_name(name) not in reported]
    return rows


def diag_table(rows: list[dict[str, str]]) -> list[str]:
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) for c in DIAG_COLUMNS}
    line = "  ".join
    return [line(c.upper().ljust(widths[c]) for c in DIAG_COLUMNS).rstrip()] + [
        line(r[c].ljust(widths[c]) for c in DIAG_COLUMNS).rstrip() for r in rows]


def diag(terminal: Session, out: Print) -> int:
    """The table of every node's latest status (:func:`diag_rows`). Exit status: 0 when every
    node is OK, 1 when one is not (WARN, ERROR, STALE, GONE, MISSING) or no node of ours is there."""
    rows = diag_rows(terminal)
    out("\n".join(diag_table(rows)) if rows else
        f"no status on {topics.DIAGNOSTICS.name} and none of the rig's nodes within {terminal.timeout_s:g} s")
    return 0 if rows and all(r["level"] == "OK" for r in rows) else 1

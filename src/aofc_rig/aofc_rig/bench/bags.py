"""`make bench-bags`: every `rig bag` tool's time, messages per second and peak RSS on long
synthetic bags written directly (no graph runs), at two lengths, so that what grows with a bag's
length shows. The loop's seven topics every step, as a lockstep run records them, and every
simulated second a /diagnostics message of each of the rig's five nodes (:func:`node_status`);
split into files of SPLIT_BYTES, zstd_fast.

    python -m aofc_rig.bench.bags [MESSAGES ...]     (default: 200000 2000000)
"""
from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message

from rig_bag import reader
from rig_bag.bag import BagWriter, TopicInfo
from rig_common import cdr, messages, topics

MS = 1_000_000
SPLIT_BYTES = 20_000_000
"""[B] The synthetic bags' split size."""
PER_STEP = len(topics.SAMPLES) + 1
"""Messages a step: the six loop topics and /clock."""
STATUS_VALUES = 30
"""Key-value pairs of a synthetic node status: the recorder's in the hour's soak had 27-34, the
plant's about 20 (the statuses of the hour's bag: 37-71 columns)."""
NODES = ("pendulum_node", "actuator_node", "aofc_node", "reference_node", "recorder_node")


def node_status(node: str, second: int, values: int = STATUS_VALUES) -> bytes:
    """A DiagnosticArray as a node of the rig publishes it every second: one status of ``values``
    counters, serialized."""
    status = DiagnosticStatus(name=f"{node}: status", hardware_id=node, message="ok",
                              values=[KeyValue(key=f"counter {i}", value=str(second * i)) for i in range(values)])
    array = DiagnosticArray(status=[status])
    array.header.stamp.sec = second
    return serialize_message(array)


def synthetic_bag(path: Path, messages_wanted: int) -> int:
    """A lockstep-like bag of about ``messages_wanted`` messages at ``path``; returns its count."""
    loop = topics.SAMPLES
    layouts = {t.name: messages.layout(t) for t in loop}
    names = ["/" + t.name for t in loop] + [topics.CLOCK.name, topics.DIAGNOSTICS.name]
    writer = BagWriter(path, [TopicInfo.of(name, t.type_name, t.qos)
                              for name, t in zip(names, (*loop, topics.CLOCK, topics.DIAGNOSTICS), strict=True)],
                       max_bag_size=SPLIT_BYTES)
    written = 0
    for k in range(messages_wanted // PER_STEP):
        t = k * MS
        y = 0.8 * math.sin(k / 550)
        y_d = math.sin(k / 400)
        inner = (0.0 if k == 0 else y,) * (len(topics.INTERNALS) - 1)  # all 0 at the controller's initial state
        values = {topics.ENCODERS.name: (0.0, 0.0, y), topics.REFERENCE.name: (y_d,),
                  topics.INTERNALS_TOPIC.name: (*inner, y_d)}
        for topic in loop:
            row = values.get(topic.name) or (y,) * len(topic.names)
            writer.write("/" + topic.name, layouts[topic.name].encode(t, row), t + 10_000, t)
        writer.write(topics.CLOCK.name, cdr.encode_clock(t), t + 10_000, t)
        written += PER_STEP
        if k % 1000 == 999:
            for node in NODES:
                writer.write(topics.DIAGNOSTICS.name, node_status(node, k // 1000), t + 20_000, t)
            written += len(NODES)
    writer.close()
    return written


_STARTER = ("import os, subprocess, sys; p = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, "
            "stderr=subprocess.DEVNULL); _, s, u = os.wait4(p.pid, 0); "
            "print(u.ru_maxrss, os.waitstatus_to_exitcode(s))")
"""Starts a command and prints its peak RSS [kB] and exit status. A child's peak RSS counts from the
resident size of the process that forked it (Linux keeps it across exec): started from the bench
itself, which holds a soak's record, every tool of the hour's soak read 9,493 MB, the bench's own."""


def measured(args: list[str]) -> tuple[float, float, int]:
    """(wall s, peak RSS MB, exit status) of one command, started by a small process of its own."""
    start = time.perf_counter()
    rss_kb, status = subprocess.run([sys.executable, "-c", _STARTER, *args], capture_output=True, text=True,
                                    check=True).stdout.split()
    return time.perf_counter() - start, int(rss_kb) / 1024, int(status)


def tools(bag: Path, out: Path) -> dict[str, list[str]]:
    rig = str(Path(sys.executable).parent / "rig")
    return {"info": [rig, "bag", "info", str(bag)],
            "export (csv)": [rig, "bag", "export", str(bag), "--out", str(out / "csv")],
            "export (parquet)": [rig, "bag", "export", str(bag), "--out", str(out / "parquet"), "--format", "parquet"],
            "export --trajectory": [rig, "bag", "export", str(bag), "--out", str(out / "trajectory"), "--trajectory"],
            "replay-controller": [rig, "bag", "replay-controller", str(bag), "--json"]}


def on_bag(bag: Path, out: Path) -> dict[str, object]:
    """The bag's size and files, and every tool's wall time, messages per second and peak RSS on it
    (their outputs under ``out``, a new folder)."""
    info = reader.read_info(bag, verify=False)
    files = [f.stat().st_size for f in info.files]
    result = {"path": str(bag), "messages": info.message_count, "mb": sum(files) / 1e6, "files": len(files),
              "tools": {}}
    for name, command in tools(bag, out).items():
        wall, rss, code = measured(command)
        result["tools"][name] = {"wall_s": wall, "messages_per_s": info.message_count / wall, "peak_rss_mb": rss,
                                 "exit": code}
    return result


def main(argv: list[str] | None = None) -> int:
    lengths = [int(a) for a in (sys.argv[1:] if argv is None else argv)] or [200_000, 2_000_000]
    print("| messages | bag MB (files) | tool | wall s | messages/s | peak RSS MB |")
    print("|---|---|---|---|---|---|")
    for wanted in lengths:
        with tempfile.TemporaryDirectory(prefix="rig-bench-bags-") as folder:
            bag = Path(folder) / "synthetic"
            synthetic_bag(bag, wanted)
            result = on_bag(bag, Path(folder) / "out")
            for name, t in result["tools"].items():
                print(f"| {result['messages']} | {result['mb']:.0f} ({result['files']}) | {name} | {t['wall_s']:.1f} | "
                      f"{t['messages_per_s']:,.0f} | {t['peak_rss_mb']:.0f}"
                      f"{'' if t['exit'] in (0, 1) else ' (exit ' + str(t['exit']) + ')'} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

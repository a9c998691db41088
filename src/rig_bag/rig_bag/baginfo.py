"""`rig bag info`: a bag's summary as text or JSON."""
from __future__ import annotations

from .parameter_log import parameters_in
from .reader import BagInfo
from .restarts import line, restarts


def _qos(profiles: list) -> str:
    return "; ".join(f"{p.get('reliability')}, {p.get('history')} {p.get('depth')}, {p.get('durability')}"
                     for p in profiles) or "-"


def _parameters(info: BagInfo) -> dict:
    """Each node's recorded parameters: the values at its start and every change after, at a
    time relative to the bag's start [s]."""
    return {node: {"initial": record.initial,
                   "changes": [{"t_s": (t - info.start_ns) / 1e9, "name": name, "value": value}
                               for t, name, value in record.changes]}
            for node, record in sorted(parameters_in(info).items())}


def as_dict(info: BagInfo) -> dict:
    """The summary; each topic's ``rate_hz`` is over its own span (rig_bag.reader.TopicSummary)."""
    return {"path": str(info.path), "file": str(info.mcap), "files": [str(f) for f in info.files],
            "missing": [str(f) for f in info.missing], "duration_s": info.duration_s,
            "start_ns": info.start_ns, "end_ns": info.end_ns, "messages": info.message_count,
            "topics": [{"name": t.name, "type": t.type_name, "count": t.count, "rate_hz": t.rate_hz,
                        "first_ns": t.first_ns, "last_ns": t.last_ns, "qos": t.qos_profiles,
                        "type_hash": t.type_hash} for t in info.topics],
            "parameters": _parameters(info),
            "restarts": restarts(info)}


def text(info: BagInfo) -> str:
    lines = [f"bag:       {info.path}",
             f"file:      {info.mcap.name}" if len(info.files) == 1 else
             f"files:     {len(info.files)} ({', '.join(f.name for f in info.files)})",
             *([f"missing:   {', '.join(f.name for f in info.missing)} (listed in metadata.yaml; the rest read)"]
               if info.missing else []),
             f"duration:  {info.duration_s:.3f} s (log time {info.start_ns} .. {info.end_ns} ns)",
             f"messages:  {info.message_count}", "topics:"]
    summary = as_dict(info)
    for t in summary["topics"]:
        rate = f"{t['rate_hz']:.1f} Hz" if t["rate_hz"] else "-"
        lines.append(f"  {t['name']:24s} {t['type']:32s} {t['count']:8d} msgs  {rate:>10s}  "
                     f"QoS {_qos(t['qos'])}")
    restarted = line(summary["restarts"])
    if restarted is not None:
        lines.append(restarted)
    lines.append("parameters:" if summary["parameters"] else "parameters: none recorded (no /parameter_events)")
    for node, record in summary["parameters"].items():
        lines.append(f"  {node}: {len(record['initial'])} at start, {len(record['changes'])} changed during the bag")
        values = dict(record["initial"])
        for c in record["changes"]:
            lines.append(f"    t = {c['t_s']:.3f} s  {c['name']}: {values.get(c['name'])} -> {c['value']}")
            values[c["name"]] = c["value"]
    return "\n".join(lines)

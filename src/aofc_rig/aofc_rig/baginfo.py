"""`rig bag info`: a bag's summary as text or JSON."""
from __future__ import annotations

from rig_bag.reader import BagInfo


def _qos(profiles: list) -> str:
    return "; ".join(f"{p.get('reliability')}, {p.get('history')} {p.get('depth')}, {p.get('durability')}"
                     for p in profiles) or "-"


def as_dict(info: BagInfo) -> dict:
    def rate(n: int) -> float | None:
        return n / info.duration_s if info.duration_s > 0 else None
    return {"path": str(info.path), "file": str(info.mcap), "duration_s": info.duration_s,
            "start_ns": info.start_ns, "end_ns": info.end_ns, "messages": info.message_count,
            "topics": [{"name": t.name, "type": t.type_name, "count": t.count, "rate_hz": rate(t.count),
                        "qos": t.qos_profiles, "type_hash": t.type_hash} for t in info.topics]}


def text(info: BagInfo) -> str:
    lines = [f"bag:       {info.path}", f"file:      {info.mcap.name}",
             f"duration:  {info.duration_s:.3f} s (log time {info.start_ns} .. {info.end_ns} ns)",
             f"messages:  {info.message_count}", "topics:"]
    for t in as_dict(info)["topics"]:
        rate = f"{t['rate_hz']:.1f} Hz" if t["rate_hz"] else "-"
        lines.append(f"  {t['name']:24s} {t['type']:32s} {t['count']:8d} msgs  {rate:>10s}  "
                     f"QoS {_qos(t['qos'])}")
    return "\n".join(lines)

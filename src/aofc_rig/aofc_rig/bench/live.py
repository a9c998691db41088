"""`rig bench --live`: what the Foxglove bridge costs the real-time loop (docs/live-view.md, "Live view").

The realtime graph as processes (the default layout) and the recorder's, four times: without a
bridge, with a bridge that no client uses, with a client subscribed to every loop topic at full
rate, and with the same client at ``max_rate_hz`` 50. Per case: the plant's on-time fraction and answer latency
(its own record, as `rig bench`), the bridge's CPU, and per loop topic what reached the client
against what the run's record holds.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from aofc_experiments import scenarios
from aofc_rig.bench.realtime import PERIOD_US
from rig_bag.recorder_node import source_time_ns
from rig_common import procstats, topics

CASES = (("no_bridge", None, False), ("bridge_no_client", 0.0, False), ("client_full_rate", 0.0, True),
         ("client_50_hz", 50.0, True))
"""(name, the bridge's max_rate_hz or None for no bridge, whether a client subscribes)."""
DRAIN_S = 2.0
"""Wall time the client has, after the run, to receive what the bridge still forwards."""
LOOP_CHANNELS = tuple("/" + t.name for t in topics.SAMPLES)


def run(scenario_name: str = "proposed", duration: float = 20.0, scheduling=None, plot: Path | None = None
        ) -> dict[str, object]:
    """Every case's figures, keyed by case name (the keys of `rig bench --live --json`); ``plot``:
    also draw the layout's plots from the full-rate client's frames there (rig_foxglove.layout_plot)."""
    scenario = scenarios.get(scenario_name)
    return {"live_duration_s": duration, "scenario": scenario_name,
            **{name: _case(scenario, duration, rate, client, scheduling, plot if client and rate == 0.0 else None)
               for name, rate, client in CASES}}


def _case(scenario, duration: float, rate: float | None, with_client: bool, scheduling,
          plot: Path | None) -> dict[str, object]:
    from aofc_rig.graph import bridge as live, run as graph
    from rig_foxglove.client import Client

    if rate is None:
        return _plant(graph.run(scenario, "realtime", duration, True, scheduling=scheduling))
    with live.bridge(0, {"max_rate_hz": rate}, echo=None) as bridge:
        client = Client(bridge.url) if with_client else None
        try:
            ids = client.subscribe(*LOOP_CHANNELS) if client else {}
            if client:
                client.start_reading()
            start, before = time.monotonic(), procstats.usage(bridge.process.pid)
            run = graph.run(scenario, "realtime", duration, True, scheduling=scheduling)
            wall, after = time.monotonic() - start, procstats.usage(bridge.process.pid)
            if client:
                _drain(client, ids)
            if plot is not None:
                from rig_foxglove import layout_plot

                layout_plot.draw(client.received, ids, plot)
        finally:
            if client:
                client.close()
    cpu = 100.0 * (after.cpu_s - before.cpu_s) / wall if before and after else float("nan")  # None: bridge gone
    result = {**_plant(run), "bridge_cpu_pct": cpu}
    if client:
        result["channels"] = {name: _reached(client.received.payloads.get(sid, []), run.received[name.lstrip("/")],
                                             every=rate == 0.0)
                              for name, sid in ids.items()}
    return result


def _plant(run) -> dict[str, float]:
    """The run's timing at the plant, under plant_* names."""
    return {f"plant_{key}": value for key, value in run.loop.figures(PERIOD_US).items()}


def _drain(client, ids: dict[str, int]) -> None:
    """Wait until no more frames come (or DRAIN_S passes)."""
    deadline, count = time.monotonic() + DRAIN_S, -1
    while time.monotonic() < deadline:
        now = sum(len(client.received.payloads.get(sid, [])) for sid in ids.values())
        if now == count:
            return
        count = now
        time.sleep(0.2)


def _reached(payloads: list[bytes], probed: np.ndarray, every: bool) -> dict[str, float]:
    """What one channel brought the client: distinct stamps and their rate (over their own span);
    with ``every`` message forwarded, also the stamps the probe received (from the client's first
    on) that the client did not."""
    got = {source_time_ns(p) for p in payloads}
    span_s = (max(got) - min(got)) / 1e9 if len(got) > 1 else float("nan")
    reached: dict[str, float] = {"received": len(got), "rate_hz": (len(got) - 1) / span_s}
    if every:
        expected = probed[probed >= min(got)] if got else probed
        reached["lost"] = int(sum(1 for ns in expected.tolist() if ns not in got))
    return reached


def text(result: dict[str, object]) -> str:
    """The figures as lines of text."""
    lines = [f"live view, realtime process run, {result['live_duration_s']:g} s each:"]
    for name, _, _ in CASES:
        case = result[name]
        line = (f"  {name:17s} plant on time {100 * case['plant_on_time_fraction']:6.2f}%  "
                f"latency p99 {case['plant_latency_p99_us']:5.0f} us  max {case['plant_latency_max_us']:6.0f} us")
        if "bridge_cpu_pct" in case:
            line += f"  bridge cpu {case['bridge_cpu_pct']:5.1f}%"
        if "channels" in case:
            channels = case["channels"].values()
            lost = [c["lost"] for c in channels if "lost" in c]
            line += (f"  client: {sum(c['received'] for c in channels)} messages, "
                     f"{min(c['rate_hz'] for c in channels):.0f}-{max(c['rate_hz'] for c in channels):.0f} Hz "
                     "per channel" + (f", lost {sum(lost)}" if lost else ""))
        lines.append(line)
    return "\n".join(lines)

"""`rig bag replay-controller`: feed a bag's encoder and reference samples through a fresh
controller and compare its commands with the recorded ones (a controller regression check).

Exact for lockstep bags (sample and reference share each stamp). For realtime bags each
sample is paired with the latest reference stamped at or before it, which approximates what
the live controller saw."""
from __future__ import annotations

import bisect
import dataclasses
import math
from pathlib import Path

import yaml

from aofc_controller import controller as ctl
from aofc_controller.params import ControllerParams
from rig_bag.bag import BagError
from rig_bag.reader import iter_messages, read_info
from rig_common import messages, topics


def params_from_file(path: Path | None) -> ControllerParams:
    """The controller parameters of an aofc_node parameter file (defaults for what it omits)."""
    if path is None:
        return ControllerParams()
    try:
        document = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise BagError(f"--params {path}: cannot read it ({type(error).__name__})") from None
    values = {}
    for node in (document or {}).values():
        if isinstance(node, dict) and isinstance(node.get("ros__parameters"), dict):
            values.update(node["ros__parameters"])
    fields = {f.name for f in dataclasses.fields(ControllerParams)}
    try:
        return ControllerParams(**{k: v for k, v in values.items() if k in fields})
    except (TypeError, ValueError) as error:
        raise BagError(f"--params {path}: {error}") from None


def _records(bag: Path) -> dict[str, dict[int, tuple]]:
    wanted = {"/" + t.name: messages.layout(t) for t in (topics.ENCODERS, topics.REFERENCE, topics.COMMAND)}
    rows: dict[str, dict[int, tuple]] = {name: {} for name in wanted}
    for channel, _, message in iter_messages(read_info(bag, verify=False), topics=list(wanted)):
        read = wanted[channel.topic].read(message.data)
        if read is not None:
            rows[channel.topic][read[0]] = read[1]
    missing = [name for name, r in rows.items() if not r]
    if missing:
        raise BagError(f"{bag}: no messages on {missing}; record the encoders, reference and command topics")
    return rows


def replay(bag: Path, params: ControllerParams) -> dict[str, object]:
    rows = _records(bag)
    samples, references, commands = (rows["/" + t.name] for t in (topics.ENCODERS, topics.REFERENCE, topics.COMMAND))
    ref_stamps = sorted(references)
    controller = ctl.Controller(params)
    state = controller.initial_state()
    compared, differing, worst, sum_sq, first = 0, 0, 0.0, 0.0, None
    for ns in sorted(samples):
        i = bisect.bisect_right(ref_stamps, ns) - 1
        if i < 0:
            continue
        state, out = ctl.step(controller, state, samples[ns][2], references[ref_stamps[i]][0])
        if ns not in commands:
            continue
        delta = out.u - commands[ns][0]
        compared += 1
        if delta != 0.0:
            differing += 1
            first = ns if first is None else first
            worst = max(worst, abs(delta))
            sum_sq += delta * delta
    return {"compared": compared, "differing": differing, "identical": compared > 0 and differing == 0,
            "max_abs_du": worst, "rms_du": math.sqrt(sum_sq / compared) if compared else 0.0,
            "first_difference_s": None if first is None else first / 1e9}

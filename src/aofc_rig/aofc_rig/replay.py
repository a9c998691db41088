"""`rig bag replay-controller`: feed a bag's encoder and reference samples through a fresh
controller and compare its commands with the recorded ones (a controller regression check).

Exact for lockstep bags (sample and reference share each stamp). For realtime bags each
sample is paired with the latest reference stamped at or before it, which approximates what
the live controller saw.

A fresh controller starts from its initial state, so only a bag that starts at the loop's first
sample can be reproduced (a recorder started after the loop cannot). The criterion is the
controller's own record, `controller/internals` at the stamp of the bag's first replayed sample:
y_m and ê are states of the model (13) and observer (31), which have no feedthrough, and u_nn is
M̂ᵀσ with M̂(0) = 0, so all four are exactly 0 at the initial state whatever the parameters, and
not all 0 once the loop has moved. (Stamps cannot tell: lockstep ones start at 0 but realtime
ones are wall-clock times.) Without an internals message at that stamp the answer is unknown.

Times are given after the bag's first replayed sample (its stamp is the origin); the stamps
themselves are the run's ROS time: simulated in lockstep, the epoch in realtime."""
from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from aofc_controller import controller as ctl
from aofc_controller.params import ControllerParams
from rig_bag.bag import BagError
from rig_bag.parameter_log import parameters_in
from rig_bag.reader import BagInfo, iter_messages
from rig_common import messages, params_file, topics

CONTROLLER_NODE = "aofc_node"
ZERO_AT_START = ("y_m", "e_hat1", "e_hat2", "u_nn")
"""The internals that are exactly 0 at the controller's initial state (see the module's docstring)."""


def _params(values: dict, source: str) -> ControllerParams:
    fields = {f.name for f in dataclasses.fields(ControllerParams)}
    try:
        return ControllerParams(**{k: v for k, v in values.items() if k in fields})
    except (TypeError, ValueError) as error:
        raise BagError(f"{source}: {error}") from None


def params_from_file(path: Path) -> ControllerParams:
    """The controller parameters an aofc_node would take from this params file (its sections that
    match /aofc_node as rcl matches them; defaults for what they omit)."""
    try:
        document = params_file.load(str(path))
    except params_file.ParamsFileError as error:
        raise BagError(f"--params: {error}") from None
    values = {}
    for key, section in document.items():
        if params_file.node_pattern(str(key)).fullmatch("/" + CONTROLLER_NODE) and isinstance(section, dict) \
                and isinstance(section.get(params_file.PARAMETERS_KEY), dict):
            values.update(section[params_file.PARAMETERS_KEY])
    return _params(values, f"--params {path}")


@dataclass(frozen=True)
class ReplayParams:
    """What the fresh controller runs with: ``source`` is "file" (--params), "bag" (the controller's
    parameters recorded in the bag, in force at its first sample) or "defaults" (the bag recorded
    none); ``later_changes``, the recorded changes after the first sample, which are not replayed."""

    params: ControllerParams
    source: str
    later_changes: int = 0


def replay_params(info: BagInfo, path: Path | None) -> ReplayParams:
    if path is not None:
        return ReplayParams(params_from_file(path), "file")
    recorded = [r for node, r in parameters_in(info).items() if node.rpartition("/")[2] == CONTROLLER_NODE]
    first = next((t.first_ns for t in info.topics if t.name == "/" + topics.ENCODERS.name), None)
    if not recorded or first is None:
        return ReplayParams(ControllerParams(), "defaults")
    record = recorded[0]
    return ReplayParams(_params(record.at(first), f"{info.path}: the recorded {CONTROLLER_NODE} parameters"), "bag",
                        sum(t > first for t, _, _ in record.changes))


def _records(info: BagInfo) -> dict[str, dict[int, tuple]]:
    """Per topic, the values by stamp; the internals are optional."""
    required = ["/" + t.name for t in (topics.ENCODERS, topics.REFERENCE, topics.COMMAND)]
    wanted = {"/" + t.name: messages.layout(t) for t in (topics.ENCODERS, topics.REFERENCE, topics.COMMAND,
                                                           topics.INTERNALS_TOPIC)}
    rows: dict[str, dict[int, tuple]] = {name: {} for name in wanted}
    for channel, _, message in iter_messages(info, topics=list(wanted)):
        read = wanted[channel.topic].read(message.data)
        if read is not None:
            rows[channel.topic][read[0]] = read[1]
    missing = [name for name in required if not rows[name]]
    if missing:
        raise BagError(f"{info.path}: no messages on {missing}; record the encoders, reference and command topics")
    return rows


def _state_at(internals: dict[int, tuple], stamp: int | None) -> dict[str, float] | None:
    """The recorded internals of ZERO_AT_START at ``stamp``, None if not recorded."""
    values = None if stamp is None else internals.get(stamp)
    return None if values is None else {name: values[topics.INTERNALS.index(name)] for name in ZERO_AT_START}


def replay(info: BagInfo, chosen: ReplayParams) -> dict[str, object]:
    """The comparison. Keys: compared, differing, identical, max_abs_du, rms_du; first_difference_s
    (its stamp [s]), start_stamp_s (the first replayed sample's), first_difference_after_start_s;
    state_at_start (the recorded ZERO_AT_START there, or None) and starts_at_initial_state (True,
    False, or None when unknown); params_source and later_parameter_changes (ReplayParams)."""
    params = chosen.params
    rows = _records(info)
    samples, references, commands = (rows["/" + t.name] for t in (topics.ENCODERS, topics.REFERENCE, topics.COMMAND))
    ref_stamps = sorted(references)
    controller = ctl.Controller(params)
    state = controller.initial_state()
    compared, differing, worst, sum_sq, first, start = 0, 0, 0.0, 0.0, None, None
    for ns in sorted(samples):
        i = bisect.bisect_right(ref_stamps, ns) - 1
        if i < 0:
            continue
        start = ns if start is None else start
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
    recorded = _state_at(rows["/" + topics.INTERNALS_TOPIC.name], start)
    return {"compared": compared, "differing": differing, "identical": compared > 0 and differing == 0,
            "max_abs_du": worst, "rms_du": math.sqrt(sum_sq / compared) if compared else 0.0,
            "first_difference_s": None if first is None else first / 1e9,
            "start_stamp_s": None if start is None else start / 1e9,
            "first_difference_after_start_s": None if first is None else (first - start) / 1e9,
            "state_at_start": recorded,
            "starts_at_initial_state": None if recorded is None else all(v == 0.0 for v in recorded.values()),
            "params_source": chosen.source, "later_parameter_changes": chosen.later_changes}


def text(result: dict[str, object]) -> str:
    """The verdict as one line."""
    if result["starts_at_initial_state"] is False:
        state = ", ".join(f"{name} {value:.6g}" for name, value in result["state_at_start"].items())
        return ("does not start at the controller's initial state, so no fresh controller can reproduce it "
                f"(its first sample's internals: {state}; all 0 at the start): record from before the loop starts")
    with_params = f" (parameters: {result['params_source']})"
    if result["later_parameter_changes"]:
        with_params += (f"; the bag records {result['later_parameter_changes']} change(s) of the controller's "
                        "parameters after its first sample, which the replay does not make")
    if result["identical"]:
        return f"identical: {result['compared']} commands{with_params}"
    unknown = ("; no controller/internals at the bag's first sample: whether it starts at the controller's "
               "initial state is unknown") if result["starts_at_initial_state"] is None else ""
    first = result["first_difference_after_start_s"]
    where = "" if first is None else f", first at t = {first:.3f} s after the bag's first sample"
    return (f"different: {result['differing']} of {result['compared']} commands; max |du| "
            f"{result['max_abs_du']:.6g} V, rms {result['rms_du']:.6g} V{where}{unknown}{with_params}")

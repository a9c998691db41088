"""`rig bag replay-controller`: answer a bag's encoder samples with a fresh controller as the
live one answered them, and compare its commands with the recorded ones (a controller regression
check).

A command carries the stamp of the sample it answers, so the replay steps the controller on
exactly the samples the live one answered, in their order, and skips the others: in realtime the
controller reads only the newest sample (topics.NEWEST_QOS), so a sample that came while it was
busy, or before its loop closed, was never answered and never moved its state. Each step is
:func:`ctl.step` on one sample, as aofc_node's _answer then _advance.
The reference each answer used is the y_d the controller's internals record (:func:`_reference`).
The result says how many samples were skipped, and how many answers the bag lost the sample of.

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

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from rig_controllers.interface import host_advance, host_output

from rig_bag.bag import BagError
from rig_bag.parameter_log import parameters_in
from rig_bag.reader import BagInfo, iter_messages
from rig_bag.restarts import restarts as restarted
from rig_bag.tables import by_stamp
from rig_common import params_file, topics
from rig_controllers import registry

CONTROLLER_NODE = "aofc_node"
ZERO_AT_START = ("y_m", "e_hat1", "e_hat2", "u_nn")
"""The internals that are exactly 0 at the controller's initial state (see the module's docstring)."""


def _params(values: dict, source: str, controller: str | None = None):
    """The parameters of ``controller`` (default: the one ``values`` name, else the paper's) from
    ``values``, defaults for what they omit."""
    name = controller or values.get("controller", registry.PAPER)
    try:
        cls = registry.find(name).Params
        fields = {f.name for f in dataclasses.fields(cls)}
        return name, cls(**{k: v for k, v in values.items() if k in fields})
    except (TypeError, ValueError) as error:
        raise BagError(f"{source}: {error}") from None


def params_from_file(path: Path, controller: str | None = None):
    """(the controller, its parameters) an aofc_node would take from this params file (its sections
    that match /aofc_node as rcl matches them; defaults for what they omit)."""
    try:
        document = params_file.load(str(path))
    except params_file.ParamsFileError as error:
        raise BagError(f"--params: {error}") from None
    values = {}
    for key, section in document.items():
        if params_file.node_pattern(str(key)).fullmatch("/" + CONTROLLER_NODE) and isinstance(section, dict) \
                and isinstance(section.get(params_file.PARAMETERS_KEY), dict):
            values.update(section[params_file.PARAMETERS_KEY])
    return _params(values, f"--params {path}", controller)


@dataclass(frozen=True)
class ReplayParams:
    """What the fresh controller runs with: ``source`` is "file" (--params), "bag" (the controller's
    parameters recorded in the bag, in force at its first sample) or "defaults" (the bag recorded
    none); ``later_changes``, the recorded changes after the first sample, which are not replayed."""

    params: object
    """The hosted controller's parameters (ControllerParams for the paper's)."""
    source: str
    later_changes: int = 0
    restarts_t_s: tuple[float, ...] = ()
    """When the controller restarted during the bag [s from its start] (rig_bag.restarts)."""
    controller: str = registry.PAPER
    """The controller replayed (--controller, else the one the bag's aofc_node hosted)."""


def first_sample_ns(info: BagInfo) -> int | None:
    """The log time of the bag's first encoder sample, read from its first chunk: the bag need not
    be verified, a pass over all of it, before the replay's own pass (which checks every CRC)."""
    first = next(iter_messages(info, topics=["/" + topics.ENCODERS.name]), None)
    return None if first is None else first[2].log_time


def replay_params(info: BagInfo, path: Path | None, controller: str | None = None) -> ReplayParams:
    """What the replay runs: ``controller`` (default: the one the bag's controller node hosted) with
    the parameters of the file ``path``, else those recorded in the bag, else its defaults."""
    recorded = [r for node, r in parameters_in(info).items() if node.rpartition("/")[2] == CONTROLLER_NODE]
    restarts = tuple(restarted(info).get(CONTROLLER_NODE, []))
    if path is not None:
        name, params = params_from_file(path, controller)
        return ReplayParams(params, "file", restarts_t_s=restarts, controller=name)
    first = first_sample_ns(info)
    if not recorded or first is None:
        name, params = _params({}, f"{info.path}", controller)
        return ReplayParams(params, "defaults", restarts_t_s=restarts, controller=name)
    record = recorded[0]
    name, params = _params(record.at(first), f"{info.path}: the recorded {CONTROLLER_NODE} parameters", controller)
    return ReplayParams(params, "bag", sum(t > first for t, _, _ in record.changes), restarts, name)


LOOP = (topics.ENCODERS, topics.REFERENCE, topics.COMMAND, topics.INTERNALS_TOPIC)
Y_D = topics.INTERNALS.index("y_d")


@dataclass
class Tally:
    """The comparison so far, answer by answer (nothing kept per answer: a bag of any length)."""

    compared: int = 0
    differing: int = 0
    max_abs_du: float = 0.0
    sum_du2: float = 0.0
    first_difference: int | None = None
    start: int | None = None
    """The stamp of the first answer replayed."""
    state_at_start: dict[str, float] | None = None
    skipped: int = 0
    unpaired: int = 0
    seen: dict[str, int] = field(default_factory=lambda: dict.fromkeys((t.name for t in LOOP), 0))

    def add(self, ns: int, du: float | None) -> None:
        if du is None:
            return
        self.compared += 1
        if du != 0.0:
            self.differing += 1
            self.max_abs_du = max(self.max_abs_du, abs(du))
            self.sum_du2 += du * du
            if self.first_difference is None:
                self.first_difference = ns


def _state_at(internals: tuple | None) -> dict[str, float] | None:
    """The recorded internals of ZERO_AT_START in ``internals`` that the controller has (a hosted
    controller's lack some: NaN), None if none is recorded."""
    if internals is None:
        return None
    found = {name: internals[topics.INTERNALS.index(name)] for name in ZERO_AT_START}
    return {name: value for name, value in found.items() if not math.isnan(value)} or None


def _answers(info: BagInfo, chosen: ReplayParams) -> Tally:
    """A fresh controller answers the samples the live one answered, in order of their stamps,
    each once (it publishes its command and its internals together, so either shows an answer:
    the bag may have lost the other). The reference of an answer is the y_d its internals record;
    in a bag without it (recorded before the internals held y_d), the latest reference stamped at
    or before the sample, exact in lockstep, and in realtime wrong only if a reference stamped just
    after a switch reached the controller first. An answer whose sample, or every reference
    before it, the bag lacks cannot be made (``unpaired``)."""
    try:
        controller = registry.make(chosen.controller, chosen.params)
    except ValueError as error:
        raise BagError(str(error)) from None
    state = controller.initial_state()
    tally, latest = Tally(), None
    encoders, reference, command, internals_topic = (t.name for t in LOOP)
    for ns, group in by_stamp(info, LOOP):
        for name in group:
            tally.seen[name] += 1
        latest = group[reference][0] if reference in group else latest
        sample, recorded, internals = group.get(encoders), group.get(command), group.get(internals_topic)
        if recorded is None and internals is None:
            tally.skipped += sample is not None
            continue
        y_d = None if sample is None else internals[Y_D] if internals is not None else latest
        if y_d is None:
            tally.unpaired += 1
            continue
        if tally.start is None:
            tally.start, tally.state_at_start = ns, _state_at(internals)
        out, update = host_output(controller, state, sample[2], y_d)
        state = host_advance(controller, state, out, update)
        tally.add(ns, None if recorded is None else out.u - recorded[0])
    missing = ["/" + name for name in (encoders, reference, command) if not tally.seen[name]]
    if missing:
        raise BagError(f"{info.path}: no messages on {missing}; record the encoders, reference and command topics")
    return tally


def replay(info: BagInfo, chosen: ReplayParams) -> dict[str, object]:
    """The comparison, streamed through the bag once (rig_bag.tables.by_stamp). Keys: compared,
    differing, identical, max_abs_du, rms_du; first_difference_s (its stamp [s]), start_stamp_s
    (the first replayed sample's), first_difference_after_start_s; state_at_start (the recorded
    ZERO_AT_START there, or None) and starts_at_initial_state (True, False, or None when unknown);
    params_source and later_parameter_changes (ReplayParams); skipped (recorded samples the live
    controller never answered) and unpaired (its answers whose sample or reference the bag lacks,
    which the replay cannot make); controller_restarts_t_s (ReplayParams.restarts_t_s)."""
    tally = _answers(info, chosen)
    start, first, state = tally.start, tally.first_difference, tally.state_at_start
    return {"compared": tally.compared, "differing": tally.differing,
            "identical": bool(tally.compared) and not tally.differing, "max_abs_du": tally.max_abs_du,
            "rms_du": math.sqrt(tally.sum_du2 / tally.compared) if tally.compared else 0.0,
            "first_difference_s": None if first is None else first / 1e9,
            "start_stamp_s": None if start is None else start / 1e9,
            "first_difference_after_start_s": None if first is None else (first - start) / 1e9,
            "state_at_start": state,
            "starts_at_initial_state": None if state is None else all(v == 0.0 for v in state.values()),
            "controller": chosen.controller,
            "params_source": chosen.source, "later_parameter_changes": chosen.later_changes,
            "controller_restarts_t_s": list(chosen.restarts_t_s),
            "skipped": tally.skipped, "unpaired": tally.unpaired}


def _pairing(result: dict[str, object]) -> str:
    """What the replay left out, if anything (lockstep bags: nothing)."""
    said = f", {result['skipped']} samples skipped (never answered)" if result["skipped"] else ""
    if result["unpaired"]:
        said += f", {result['unpaired']} commands not replayed (their sample or reference is not in the bag)"
    return said


def text(result: dict[str, object]) -> str:
    """The verdict as one line."""
    if result["starts_at_initial_state"] is False:
        state = ", ".join(f"{name} {value:.6g}" for name, value in result["state_at_start"].items())
        return ("does not start at the controller's initial state, so no fresh controller can reproduce it "
                f"(its first sample's internals: {state}; all 0 at the start): record from before the loop starts")
    hosted = result.get("controller", registry.PAPER)
    which = "" if hosted == registry.PAPER else f"controller: {hosted}, "
    with_params = f"{_pairing(result)} ({which}parameters: {result['params_source']})"
    if result["later_parameter_changes"]:
        with_params += (f"; the bag records {result['later_parameter_changes']} change(s) of the controller's "
                        "parameters after its first sample, which the replay does not make")
    if result["controller_restarts_t_s"]:
        at = ", ".join(f"{t:.3f}" for t in result["controller_restarts_t_s"])
        with_params += (f"; the controller restarted during the bag (t = {at} s of it): the commands after that "
                        "came from a fresh controller, which the replay's one controller is not")
    if result["identical"]:
        return f"identical: {result['compared']} commands{with_params}"
    unknown = ("; no controller/internals at the bag's first sample: whether it starts at the controller's "
               "initial state is unknown") if result["starts_at_initial_state"] is None else ""
    first = result["first_difference_after_start_s"]
    where = "" if first is None else f", first at t = {first:.3f} s after the bag's first sample"
    return (f"different: {result['differing']} of {result['compared']} commands; max |du| "
            f"{result['max_abs_du']:.6g} V, rms {result['rms_du']:.6g} V{where}{unknown}{with_params}")

"""What a graph run is to do, before anything starts: the nodes' parameters for a scenario,
the remappings of a faulty link, how many samples, and how it is observed."""
from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml

from aofc_experiments.scenarios import CHANGEABLE, Change, Scenario, changed
from aofc_experiments.trajectory import steps_for
from aofc_rig.graph.layouts import (
    DEFAULT_LAYOUT,
    LAYOUTS,
    LOOP_PRIORITY,
    OBSERVER_PRIORITY,
    PROBE_NODE,
    RECORDER,
)
from pendulum_sim.link import LinkParams
from rig_common import schema, topics
from rig_common.node import SchedulingOptions
from rig_common.nodes import LOOP_NODES
from rig_controllers import registry

FAULT_READERS = {topics.ENCODERS.name: "aofc_node", topics.REFERENCE.name: "aofc_node",
                 topics.COMMAND.name: "actuator_node", topics.APPLIED.name: "pendulum_node"}
"""The loop's links a Fault can be put on, and the node reading each (the probe and the
recorder keep reading the topic itself)."""


class GraphError(RuntimeError):
    """The graph did not run to the end (a node failed, a message never came)."""


@dataclass(frozen=True)
class Fault:
    """A faulty link (pendulum_sim.fault_node) on ``topic``, in front of the node that reads it."""

    topic: str
    link: LinkParams

    def __post_init__(self) -> None:
        if self.topic not in FAULT_READERS:
            raise ValueError(f"a fault can be put on one of {', '.join(FAULT_READERS)}, not {self.topic!r}")

    def remaps(self) -> dict[str, list[str]]:
        """Per node, its remappings: the reader reads ``faulty/<topic>`` instead."""
        faulty = f"faulty/{self.topic}"
        return {FAULT_READERS[self.topic]: [f"{self.topic}:={faulty}"],
                "fault_node": [f"in:={self.topic}", f"out:={faulty}"]}


SCENARIO_PARAMETERS = {"pendulum_node": (("plant", ""), ("encoder", "encoder.")), "actuator_node": (("actuator", ""),),
                       "aofc_node": (("controller", ""),), "reference_node": (("reference", ""),)}
"""Which of a scenario's parameter sets each loop node takes as its ROS parameters, under which prefix."""
PACE_NEEDS_LOCKSTEP = "--real-time-factor paces a lockstep run; a realtime run goes at the wall clock's"


def with_changes(scenario: Scenario, sets: list[list[str]]) -> Scenario:
    """``scenario`` with the changes of `rig sim --set-at` ([T, NODE, NAME, VALUE] each, VALUE as
    YAML reads it), each judged in time order against the values before it, as the node judges
    it; ValueError naming the first one refused."""
    changes = []
    for at, node, name, value in sets:
        if node not in {node_of(part) for part in CHANGEABLE}:
            raise ValueError(f"--set-at: NODE must be one of {', '.join(node_of(part) for part in CHANGEABLE)}, "
                             f"got {node!r}")
        part = next(part for part in CHANGEABLE if node_of(part) == node)
        try:
            changes.append(Change(float(at), part, name, yaml.safe_load(value)))
        except ValueError:
            raise ValueError(f"--set-at: T must be a number of seconds, got {at!r}") from None
    changes.sort(key=lambda c: c.at_ns)
    hosted = scenario.hosted
    part_of = {"reference": scenario.reference,
               "controller": scenario.controller if hosted is None else hosted.params}
    for i, change in enumerate(changes):
        declared = dict(schema.fields(part_of[change.part]))
        if change.name not in declared or declared[change.name].read_only:
            raise ValueError(f"--set-at: {change.name!r} is no settable parameter of {node_of(change.part)}"
                             + (" (read-only)" if change.name in declared else ""))
        try:
            params = changed(part_of[change.part], [c for c in changes[:i + 1] if c.part == change.part])
            if change.part == "controller":
                registry.make(registry.PAPER if hosted is None else hosted.name, params)
        except (ValueError, TypeError) as error:
            raise ValueError(f"--set-at: {change.name} = {change.value!r} at {change.at_s:g} s refused: "
                             f"{error}") from None
    return dataclasses.replace(scenario, changes=tuple(changes))


def node_of(part: str) -> str:
    """The node that takes a scenario's parameter set as its own (without a prefix)."""
    return next(node for node, parts in SCENARIO_PARAMETERS.items() if (part, "") in parts)


def _fields(obj, prefix: str = "") -> dict[str, object]:
    return {prefix + f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def node_parameters(scenario: Scenario, mode: str, steps: int) -> dict[str, dict[str, object]]:
    """The ROS parameters that make the four nodes run ``scenario``."""
    if scenario.nominal:
        raise ValueError("the nominal scenario has no rig to run a graph on: use --headless")
    # use_sim_time stays off: in lockstep every loop message carries its sample's stamp and no
    # node reads its ROS clock, while an rclpy time source costs each node a /clock message a step
    common = {"mode": mode, "use_sim_time": False}
    parameters = {node: {**common, **{name: value for part, prefix in parts
                                      for name, value in _fields(getattr(scenario, part), prefix).items()}}
                  for node, parts in SCENARIO_PARAMETERS.items()}
    parameters["pendulum_node"]["max_steps"] = steps
    if scenario.hosted is not None:  # the controller slot hosts another controller, with its parameters
        slot = parameters[node_of("controller")]
        for name in _fields(scenario.controller):
            del slot[name]
        slot.update(controller=scenario.hosted.name, **_fields(scenario.hosted.params))
    for change in scenario.changes:
        node = parameters[node_of(change.part)]
        node["scheduled_sets"] = "; ".join(filter(None, [node.get("scheduled_sets", ""),
                                                         f"{change.at_s!r} {change.name} {json.dumps(change.value)}"]))
    return parameters


def scenario_of(base: Scenario, values: dict[str, dict[str, object]]) -> Scenario:
    """``base`` with the parameter sets that the nodes' ROS parameters ``values`` (by node name)
    give, the inverse of :func:`node_parameters`: a node's values replace its sets' defaults, names
    of no set are ignored; a node not in ``values`` keeps ``base``'s sets."""
    changes = {}
    for node, parts in SCENARIO_PARAMETERS.items():
        if node not in values:
            continue
        for part, prefix in parts:
            cls = type(getattr(base, part))
            names = {f.name for f in dataclasses.fields(cls)}
            changes[part] = cls(**{name[len(prefix):]: value for name, value in values[node].items()
                                   if name.startswith(prefix) and name[len(prefix):] in names})
    return dataclasses.replace(base, **changes)


def loop_scheduling(mode: str, layout: int, scheduling: SchedulingOptions | None = None) -> SchedulingOptions:
    """The scheduling of the loop's node processes: ``scheduling``, by default LOOP_PRIORITY in
    realtime and normal scheduling in lockstep; a realtime loop in one process (layout 1) runs on
    the last CPU unless ``scheduling.cpus`` names others (measured: 99.5-99.9% on time pinned,
    91.7-99.2% free; docs/performance.md, "Real time"), the observers and everything else on the rest."""
    realtime = mode == "realtime"
    if scheduling is None:
        scheduling = SchedulingOptions(rt_priority=LOOP_PRIORITY if realtime else 0)
    if realtime and layout == 1 and not scheduling.cpus:
        scheduling = dataclasses.replace(scheduling, cpus=str(max(os.sched_getaffinity(0))))
    return scheduling


@dataclass
class GraphPlan:
    """One graph run. ``parameters`` and ``remaps`` are per node; a node without parameters is not
    started (the reference, when a bag being played provides it). A realtime process run is
    observed by a recorder_node process of its own, as `ros2 bag record` runs, whose bag (``record``,
    or a temporary one) is the run's record; any other run by the probe, and records in the
    observers' executor (lockstep waits for the recorder's counts)."""

    scenario: Scenario
    mode: str
    steps: int
    parameters: dict[str, dict[str, object]]
    remaps: dict[str, list[str]] = field(default_factory=dict)
    processes: bool = False
    record: Path | None = None
    progress: Callable[[int], None] | None = None
    """Called now and then with the samples done so far."""
    layout: int = DEFAULT_LAYOUT
    """Process runs: the loop's nodes in this many processes (LAYOUTS)."""
    storage: dict[str, object] = field(default_factory=dict)
    """The recorder's storage parameters (rig_bag.recorder_node.RecorderOptions: the storage preset,
    max_bag_size, max_bag_duration); none given: its defaults."""
    trajectory: bool = True
    """False: a realtime process run's bag is read back for its counts, stamps and completeness
    only, without the trajectory (the soak's: an hour's is 3.6 million rows, 430 MB)."""

    @classmethod
    def make(cls, scenario: Scenario, mode: str, duration: float | None = None, processes: bool = False,
             record: Path | None = None, with_reference: bool = True,
             progress: Callable[[int], None] | None = None, fault: Fault | None = None,
             scheduling: SchedulingOptions | None = None, layout: int = DEFAULT_LAYOUT,
             observer_priority: int = OBSERVER_PRIORITY, storage: dict[str, object] | None = None,
             real_time_factor: float = 0.0) -> "GraphPlan":
        """``scheduling``: of the loop's node processes (:func:`loop_scheduling`; a realtime run in
        this process: of this process while the loop runs), ``layout`` their number and
        ``observer_priority`` the recorder's SCHED_FIFO priority in realtime (process runs only);
        ``real_time_factor``: a lockstep run's pace (the plant's RunOptions.real_time_factor)."""
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {', '.join(map(str, LAYOUTS))} (processes), got {layout}")
        steps = steps_for(scenario.duration if duration is None else duration, scenario.controller.dt)
        parameters = node_parameters(scenario, mode, steps)
        if real_time_factor:
            if mode != "lockstep":
                raise ValueError(PACE_NEEDS_LOCKSTEP)
            parameters["pendulum_node"]["real_time_factor"] = real_time_factor
        if processes or mode == "realtime":  # a realtime loop in rig's process: scheduled as layout 1's
            scheduling = loop_scheduling(mode, layout if processes else 1, scheduling)
            for name in LOOP_NODES:
                parameters[name].update(_fields(scheduling))
        recorded_apart = processes and mode == "realtime"
        # who hears the first sample: the controller, and the probe or the recorder of its own (and a
        # recorder beside the probe), named, so that a bystander (a live view's bridge) does not count
        observers = [RECORDER] if recorded_apart else [PROBE_NODE, *([RECORDER] if record is not None else [])]
        for name in LOOP_NODES:
            parameters[name]["start_subscribers"] = 1 + len(observers)
            parameters[name]["start_readers"] = ",".join(observers)
        if not with_reference:
            del parameters["reference_node"]
        if recorded_apart:  # its bag: composition.run_processes
            parameters[RECORDER] = _fields(SchedulingOptions(rt_priority=observer_priority))
        remaps: dict[str, list[str]] = {}
        if fault is not None:
            parameters["fault_node"] = _fields(fault.link)
            remaps = fault.remaps()
        return cls(scenario, mode, steps, parameters, remaps, processes, record, progress, layout, dict(storage or {}))

    @property
    def lockstep(self) -> bool:
        return self.mode == "lockstep"

    @property
    def recorded_apart(self) -> bool:
        """A recorder_node process observes the run (realtime process runs)."""
        return RECORDER in self.parameters

    @property
    def dt(self) -> float:
        return self.scenario.controller.dt

    def process_groups(self) -> list[tuple[str, ...]]:
        """The nodes of each process of a process run, in start order: the recorder and a faulty
        link first, each alone; the loop's nodes by the layout, the plant's process last (its first
        sample starts the run)."""
        alone = [(name,) for name in (RECORDER, "fault_node") if name in self.parameters]
        loop = [group for group in (tuple(n for n in g if n in self.parameters) for g in LAYOUTS[self.layout])
                if group]
        loop.sort(key=lambda group: "pendulum_node" in group)
        return alone + loop

    def remap_args(self, name: str, scoped: bool = False) -> list[str]:
        """The ``-r`` arguments of one node (``scoped``: prefixed with its name, as in a process
        holding other nodes too)."""
        prefix = f"{name}:" if scoped else ""
        return [arg for remap in self.remaps.get(name, []) for arg in ("-r", prefix + remap)]

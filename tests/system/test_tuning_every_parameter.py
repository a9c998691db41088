"""Every settable parameter of every loop node (aofc_rig.tuning's table, read from the nodes'
declarations) changed while a rig runs, through `rig param set` and through the Foxglove bridge:
each takes effect (the node reports the new value; where the loop shows it, the loop changes) or is
refused with a one-line reason naming what is wrong, and a value its declaration refuses is refused
so. One run per path, a node's parameters in one request."""
import re
import signal
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest

from support import WAIT_S, run_process, wait_for

BIN = Path(sys.executable).parent
START_S = 60.0
"""[s] For the run's processes to start and its loop to close, on a slow machine."""
CALL_S = 60.0
"""[s] For one call (`rig param dump`, a set): layout 4's four loop processes at SCHED_FIFO on 2
cores leave normal work little CPU, and under other load a `rig param dump` took over the bench's
10 s (tune.CALL_TIMEOUT_S) there. The test asks what a set does, not how fast it answers."""
LONG_S = "3600"
"""The run's duration: longer than the test, which ends it."""
PATHS = [pytest.param("realtime", 1, "rig param set", id="realtime-layout1-cli"),
         pytest.param("realtime", 2, "rig param set", id="realtime-layout2-cli"),
         pytest.param("realtime", 4, "rig param set", id="realtime-layout4-cli"),
         pytest.param("lockstep", 1, "rig param set", id="lockstep-layout1-cli"),
         pytest.param("realtime", 1, "Foxglove bridge", id="realtime-layout1-bridge")]


@pytest.mark.parametrize("mode, layout, path", PATHS)
def test_every_settable_parameter_changes_during_a_run(processes, harness, tmp_path, mode, layout, path):
    from aofc_rig import tuning
    from aofc_rig.bench import tune

    command = [str(BIN / "rig"), "sim", "--mode", mode, "--processes", "--layout", str(layout), "--duration", LONG_S]
    log = tmp_path / "sim.log"
    sim = processes.start(command + (["--live", "0"] if path == "Foxglove bridge" else []),
                          stdout=subprocess.DEVNULL, stderr=log.open("w"))
    closed = run_process([str(BIN / "rig"), "topic", "echo", "/motor/command", "--once", "--timeout", str(START_S)],
                         START_S + 10)
    assert closed.returncode == 0, log.read_text()[-2000:]
    setter = tune.Bridge(bridge_url(log), CALL_S) if path == "Foxglove bridge" else tune.CommandLine(CALL_S)
    loop = Loop(harness())
    try:
        for node in tuning.LOOP_NODES:
            table = tuning.settable((node,))
            names = [entry.name for entry in table]
            in_force = setter.values("/" + node, names)
            nearby = {e.name: tuning.nearby(in_force[e.name], e.spec) for e in table}
            loop.before(node, in_force, nearby)
            verdicts = setter.set("/" + node, nearby)
            now = setter.values("/" + node, names)
            for name, (accepted, said) in verdicts.items():
                if accepted:
                    assert now[name] == nearby[name], (name, now[name], nearby[name])
                else:  # a finding: the value the table thought near was refused
                    assert_refused(node, name, nearby[name], said)
                    assert now[name] == in_force[name], (name, now[name])
            loop.comes_to_show(node, now)
            outside = {e.name: tuning.outside(in_force[e.name], e.spec) for e in table}
            for name, (accepted, said) in setter.set("/" + node, outside).items():
                assert not accepted, (name, outside[name], said)
                assert_refused(node, name, outside[name], said)
            back = setter.set("/" + node, in_force)
            assert all(accepted for accepted, _ in back.values()), back
            assert setter.values("/" + node, names) == in_force
            loop.comes_to_show(node, in_force)
    finally:
        if isinstance(setter, tune.Bridge):
            setter.client.close()
    assert processes.end(sim, signal.SIGTERM, timeout=30) == 130, log.read_text()[-2000:]


def bridge_url(log: Path) -> str:
    """Where `rig sim --live 0` serves the bridge, from its line on stderr."""
    from aofc_rig.graph.bridge import SERVING

    return wait_for(lambda: (found := SERVING.search(log.read_text())) and found.group(0), "the bridge's URL")


def assert_refused(node: str, name: str, value, said: str) -> None:
    """``said`` (the command's line, the bridge's status) is one line that names the parameter and
    gives the node's reason, which names the value refused or its wrong type."""
    assert "\n" not in said and re.search(rf"(^|[ /.]){re.escape(name)}\b", said), said
    reason = said.split("failed: ", 1)[-1].split("refused: ", 1)[-1]
    assert reason and reason != said and (str(value) in reason or "type" in reason), (node, name, value, said)


class Loop:
    """What the loop shows of two nodes' parameters, seen from this process (best effort, so that
    watching cannot slow the loop): the reference's y_d, and the controller's u_nn, which is 0
    without the NN."""

    def __init__(self, h) -> None:
        from aofc_rig.operate.session import OBSERVER_QOS
        from rig_common import messages, topics

        self.h = h
        self.latest: dict[str, tuple] = {}
        for topic in (topics.REFERENCE, topics.INTERNALS_TOPIC):
            messages.subscribe(h.peer, topic, lambda ns, v, name=topic.name: self.latest.__setitem__(name, v),
                               lambda reason: None, OBSERVER_QOS)

    def shows(self, node: str, values: dict) -> bool | None:
        """Whether the latest message shows these values of ``node``'s parameters; None where the
        loop does not show them: another node, or a reference that is neither square nor step."""
        from reference_gen.reference import ReferenceParams, reference
        from rig_common import topics

        if node == "aofc_node":
            internals = self.latest.get(topics.INTERNALS_TOPIC.name)
            return internals is not None and (internals[2] != 0.0) == values["use_nn"]  # u_nn
        if node != "reference_node" or values["shape"] not in ("square", "step"):
            return None
        p = ReferenceParams(**{f.name: values[f.name] for f in fields(ReferenceParams)})
        levels = {reference(p, p.start), reference(p, p.start + 0.5 / p.frequency)}  # a step's level is one
        return self.latest.get(topics.REFERENCE.name, (None,))[0] in levels

    def comes_to_show(self, node: str, values: dict) -> None:
        if self.shows(node, values) is not None:
            assert self.h.until(lambda: self.shows(node, values), WAIT_S), (node, values, self.latest)

    def before(self, node: str, in_force: dict, nearby: dict) -> None:
        """The loop shows the values in force, not yet the nearby ones."""
        self.comes_to_show(node, in_force)
        assert not self.shows(node, nearby), (node, nearby, self.latest)


def test_a_failing_rig_param_command_says_what_it_printed():
    """The bench's command-line path gives `rig param` its own timeout for every wait (its 5-s default
    is less than a slowed node's services can take) and, when the command fails, says what it printed."""
    from aofc_rig.bench import tune

    with pytest.raises(tune.CommandFailed) as failed:
        tune.CommandLine(timeout_s=3.0).values("/no_such_node", ["gamma_m"])
    assert str(failed.value) == ("`rig param dump /no_such_node --timeout 3` exited with status 1: "
                                 "rig param: Unable to find node '/no_such_node' (waited 3 s)")

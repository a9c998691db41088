"""rig_common.redesign: a realtime set's redesign built in a worker process, the same design and
the same refusals as in the node's process, and built there again when the worker cannot serve."""
import dataclasses
import os
import pickle

import pytest

from rig_common.redesign import Redesigner
from rig_controllers import registry

START_S = 120.0
"""[s] Bound on the worker's start (a fresh interpreter importing numpy and scipy), at any machine speed."""


def where_and_how(value: float) -> tuple[int, int, float]:
    """A design that tells the process and scheduling it was built with."""
    if value < 0:
        raise ValueError(f"{value} is negative")
    return os.getpid(), os.sched_getscheduler(0), value


@pytest.fixture
def redesigner():
    warnings: list[str] = []
    r = Redesigner(warnings.append)
    r.warnings = warnings
    yield r
    r.close()


def test_the_first_set_is_built_here_and_the_next_in_the_worker(redesigner):
    assert redesigner.build(where_and_how, 1.0)[0] == os.getpid()
    assert redesigner.ready(START_S)
    pid, policy, value = redesigner.build(where_and_how, 2.0)
    assert pid != os.getpid() and value == 2.0 and policy == os.SCHED_OTHER
    assert redesigner.warnings == []


def test_a_real_time_caller_starts_a_worker_at_normal_scheduling(redesigner):
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        pytest.skip("SCHED_FIFO needs root or CAP_SYS_NICE")
    try:
        redesigner.build(where_and_how, 1.0)
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    assert redesigner.ready(START_S)
    assert redesigner.build(where_and_how, 1.0)[1] == os.SCHED_OTHER


def test_the_paper_controller_is_the_same_design_from_the_worker(redesigner):
    hosted = registry.find(registry.PAPER)
    value = dataclasses.replace(hosted.Params(), gamma_m=0.75)
    redesigner.build(hosted, value)
    assert redesigner.ready(START_S)
    theirs, ours = redesigner.build(hosted, value), hosted(value)
    assert pickle.dumps(theirs) == pickle.dumps(ours)  # every matrix of the design, bit for bit


def test_a_refusal_from_the_worker_keeps_its_reason(redesigner):
    redesigner.build(where_and_how, 1.0)
    assert redesigner.ready(START_S)
    with pytest.raises(ValueError, match="-1.0 is negative"):
        redesigner.build(where_and_how, -1.0)
    assert redesigner.build(where_and_how, 3.0)[0] != os.getpid()  # the worker serves on


def test_a_worker_that_died_is_replaced_by_building_here(redesigner):
    redesigner.build(where_and_how, 1.0)
    assert redesigner.ready(START_S)
    redesigner._process.kill()
    redesigner._process.wait()
    assert redesigner.build(where_and_how, 2.0) == (os.getpid(), os.sched_getscheduler(0), 2.0)
    assert len(redesigner.warnings) == 1 and "its worker failed" in redesigner.warnings[0]
    assert redesigner.build(where_and_how, 3.0)[0] == os.getpid()


def test_a_design_that_cannot_be_sent_is_built_here(redesigner):
    assert redesigner.build(lambda value: value * 2, 2.0) == 4.0
    assert len(redesigner.warnings) == 1 and "cannot be sent to a worker" in redesigner.warnings[0]

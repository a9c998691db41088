"""Fixtures for every tier, the DDS isolation of the session, and each test's tier marker from
its folder: tests/unit, tests/graph, tests/system or tests/viewer (pytest.ini says what each holds). The
helpers the tests import are in support.py."""
import os
import shutil
import sys
from pathlib import Path

import domains
import pytest

from support import PAPER_SHORT, STUDY_SHORT_DURATIONS, Harness, Processes, end_daemons

TESTS = Path(__file__).resolve().parent
TIERS = ("unit", "graph", "system", "viewer")
"""The folders under tests/, each a marker of the same name; collected in this order, the fastest first."""

# DDS isolation for the whole session, before anything imports rclpy: a domain no other session
# holds (domains.py; searched from one the process id picks, so that sessions rarely try the same
# first), and discovery on this host only. Spare domains for tests that need a graph of their own
# beside the session's (domains.spare). (support, imported above, imports rclpy only inside its functions.)
_CLAIMS = [domains.claim(os.getpid() + i) for i in range(1 + domains.SPARES)]
"""(domain, its lock file) of the session's own domain and its spares: held until the session ends."""
os.environ["ROS_DOMAIN_ID"] = str(_CLAIMS[0][0])
os.environ[domains.SPARES_ENV] = ",".join(str(domain) for domain, _ in _CLAIMS[1:])
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.pop("RIG_EXECUTOR", None)
SESSION_MARKER = f"RIG_TEST_SESSION={os.getpid()}"
"""In the environment of everything the session starts: what finds the rig daemons it started."""
os.environ["RIG_TEST_SESSION"] = str(os.getpid())


@pytest.fixture(scope="session", autouse=True)
def daemons():
    """The rig daemons the operator commands of the session start (one per ROS domain), ended with it."""
    yield
    end_daemons(SESSION_MARKER)


def tier(item: pytest.Item) -> str:
    """The folder under tests/ that ``item``'s module is in."""
    path = item.path.resolve()
    folder = path.relative_to(TESTS).parts[0] if path.is_relative_to(TESTS) else None
    if folder not in TIERS or path.parent.parent != TESTS:
        raise pytest.UsageError(f"{item.nodeid}: a test module belongs in tests/{', tests/'.join(TIERS)}")
    return folder


def pytest_collection_modifyitems(config, items):
    """Mark every test with its tier, and run the tiers in TIERS's order (each module stays whole)."""
    for item in items:
        item.add_marker(tier(item))
    items.sort(key=lambda item: TIERS.index(tier(item)))


@pytest.fixture
def ros():
    """An rclpy context for one test; shut down afterwards (the test destroys its nodes)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rig_common.runtime import configure_dds

    configure_dds()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    yield
    rclpy.try_shutdown()


@pytest.fixture
def harness(ros):
    """``harness(*nodes)``: a Harness (support.py) of those nodes, closed after the test."""
    made = []

    def make(*nodes):
        made.append(Harness(*nodes))
        return made[-1]
    yield make
    for h in made:
        h.close()


@pytest.fixture(scope="session")
def rig_exe() -> str:
    """The `rig` entry point installed next to this interpreter (.venv/bin/rig)."""
    exe = Path(sys.executable).with_name("rig")
    found = str(exe) if exe.exists() else shutil.which("rig")
    assert found, "the rig entry point is not installed; run `make test`"
    return found


@pytest.fixture
def processes():
    """``processes.start(args, **popen_kwargs)`` starts a process that is ended after the test."""
    procs = Processes()
    yield procs
    procs.end_all()


@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    """(run, bag): the proposed scenario, 2 s in lockstep through the graph in this process,
    recorded to a bag; read by the bag tests of tests/graph and tests/system (none changes it)."""
    from aofc_experiments import scenarios
    from aofc_rig.graph import run as graph

    bag = tmp_path_factory.mktemp("bags") / "lockstep_2s"
    run = graph.run(scenarios.get("proposed"), "lockstep", 2.0, record=bag)
    return run, bag


@pytest.fixture(scope="session")
def graph_paper(tmp_path_factory):
    """`rig paper`'s run in this process: every scenario, PAPER_SHORT seconds, through the graph in
    lockstep and recorded; read by tests/graph/test_paper.py and tests/system/test_paper_cli.py."""
    from aofc_rig import paper

    return paper.run(tmp_path_factory.mktemp("paper"), duration=PAPER_SHORT)


@pytest.fixture(scope="session")
def small_study():
    """study.json's document of a study of three readings and the default, in two tasks on two
    local processes, STUDY_SHORT_DURATIONS long; read by tests/system/test_study_runs.py and, to
    compare a Dask cluster's with, tests/system/test_cluster.py."""
    from aofc_experiments import study
    from aofc_experiments.report import json_safe

    return json_safe(study.run(3, seed=4, workers=2, durations=STUDY_SHORT_DURATIONS, per_task=2))

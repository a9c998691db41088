import os
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# DDS isolation for the whole session, before anything imports rclpy: a domain of our own
# (from the process id, so that parallel sessions differ) and discovery on this host only.
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 200)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.pop("RIG_EXECUTOR", None)


@pytest.fixture
def ros():
    """An rclpy context for one test; shut down afterwards (the test destroys its nodes)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    yield
    rclpy.try_shutdown()


@pytest.fixture(scope="session")
def rig_exe() -> str:
    """The `rig` entry point installed next to this interpreter (.venv/bin/rig)."""
    exe = Path(sys.executable).with_name("rig")
    found = str(exe) if exe.exists() else shutil.which("rig")
    assert found, "the rig entry point is not installed; run `make test`"
    return found

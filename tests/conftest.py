import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def rig_exe() -> str:
    """The `rig` entry point installed next to this interpreter (.venv/bin/rig)."""
    exe = Path(sys.executable).with_name("rig")
    found = str(exe) if exe.exists() else shutil.which("rig")
    assert found, "the rig entry point is not installed; run `make test`"
    return found

"""A node process says what it does: its summary when stopped by Ctrl-C, and a start-up timeout
that names the topic (the nodes in this process: tests/graph/test_peers.py). Every wait is on an
event with a deadline."""
import signal
import subprocess

from rig_common import topics
from support import BIN, end_process, run_process


def test_a_node_stopped_by_ctrl_c_prints_its_summary(harness):
    h = harness()
    got = h.listen(topics.REFERENCE)
    proc = subprocess.Popen([str(BIN / "reference_node"), "--ros-args", "-p", "start_subscribers:=1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert h.until(lambda: len(got) >= 10, 30.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        end_process(proc, signal.SIGKILL, group=True)
    lines = err.strip().splitlines()
    assert any(x.endswith("loop closed: first reference sent on /reference") for x in lines), err
    assert lines[-1].startswith("[INFO]") and "[reference_node.stop]: stopped: samples " in lines[-1], err
    assert ", deadline misses " in lines[-1] and ", rejected inputs 0 (malformed 0)" in lines[-1]
    assert proc.returncode == 0


def test_a_start_up_timeout_exits_non_zero_naming_the_topic():
    out = run_process([str(BIN / "pendulum_node"), "--ros-args", "-p", "mode:=lockstep",
                       "-p", "startup_timeout_s:=1.0", "-r", "encoders:=/lab/enc"], 60)
    last = out.stderr.strip().splitlines()[-1]
    assert out.returncode == 1, out.stderr
    assert last.startswith("[ERROR]") and last.endswith(
        "start-up did not complete within 1 s: no subscriber on /lab/enc (encoders); no publisher on /motor/applied; "
        "no subscriber on /clock")
    assert "Traceback" not in out.stderr

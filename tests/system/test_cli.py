"""`rig sim --headless` and `rig bench` as a user runs them."""
import json
import math
import signal
import subprocess
import time

import pytest

from aofc_experiments import metrics
from aofc_rig import sim
from support import closed_pipe_run, run_process


def rig(exe, *args, timeout=120):
    return run_process([exe, *args], timeout=timeout)


def test_sim_json_prints_one_object_with_every_key(rig_exe):
    out = rig(rig_exe, "sim", "--headless", "--scenario", "proposed", "--duration", "8", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert set(report) == {"scenario", "mode", "duration_s", "wall_s", *metrics.KEYS}
    assert report["scenario"] == "proposed" and report["duration_s"] == pytest.approx(8.0)
    assert report["mode"] == "headless"
    assert report["finite"] is True and 0.0 < report["ss_error"] < 0.1


def test_sim_text_output_and_plot(rig_exe, tmp_path):
    png = tmp_path / "fig" / "out.png"
    out = rig(rig_exe, "sim", "--headless", "--scenario", "no_nn", "--duration", "1", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    assert "rms_track" in out.stdout and str(png) in out.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_metrics_that_a_short_run_cannot_define_are_null(rig_exe):
    out = rig(rig_exe, "sim", "--headless", "--duration", "1", "--json")
    assert json.loads(out.stdout)["ss_error"] is None


@pytest.mark.parametrize("args, words", [
    (["sim", "--headless", "--scenario", "nope"], "invalid choice"),
    (["sim", "--headless", "--duration", "-3"], "seconds > 0"),
    (["sim", "--headless", "--duration", "abc"], "not a number"),
    (["sim", "--headless", "--duration", "nan"], "seconds > 0"),
    (["sim", "--headless", "--processes"], "--processes"),
    (["sim", "--headless", "--real-time-factor", "1"], "--real-time-factor needs the graph"),
    (["sim", "--mode", "realtime", "--real-time-factor", "1"], "paces a lockstep run"),
    (["sim", "--real-time-factor", "-1"], "real-time factor >= 0"),
    (["sim", "--mode", "slow"], "invalid choice"),
    (["sim", "--scenario", "nominal"], "use --headless"),
    (["sim", "--layout", "2"], "needs --processes"),
    (["sim", "--processes", "--layout", "3"], "invalid choice"),
    (["sim", "--mode", "realtime", "--processes", "--scheduling", "bogus=1"], "unknown key"),
    (["sim", "--mode", "realtime", "--processes", "--scheduling", "cpus=x"], "cpus must list CPUs"),
    (["bench", "--load", "-1"], "--load"),
    (["bench", "--tune", "--soak"], "give one of them"),
    (["fly"], "invalid choice"),
])
def test_bad_input_gets_one_clear_line_and_a_non_zero_exit(rig_exe, args, words):
    out = rig(rig_exe, *args)
    assert out.returncode == 2
    assert words in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert out.stdout == ""


@pytest.mark.realtime
def test_bench_reports_its_figures(rig_exe):
    out = rig(rig_exe, "bench", "--duration", "2", "--lockstep-duration", "0.5", "--repeat", "2", "--json", timeout=300)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["controller_step"]["p99_us"] > 0 and result["headless_wall_s"]["median"] > 0
    keys = {"headless_rtf", "headless_ss_error", "lockstep_rtf", "lockstep_processes_rtf", "lockstep_processes_vs_ring",
            "realtime_on_time_fraction", "realtime_latency_p50_us", "realtime_latency_p99_us", "realtime_period_p99_us",
            "realtime_deadline_misses", "bag_messages_lost", "realtime_ss_error", "realtime_rms_vs_nominal", "nodes",
            "floor_realtime_on_time_fraction", "floor_realtime_latency_p99_us", "floor_ring_steps_per_s",
            "on_time_vs_floor_points", "p99_vs_floor", "worst", "runs", "layouts"}
    assert keys <= set(result)
    # two runs, each beside its floor: the median, and the worst run of each figure
    assert len(result["runs"]) == 2 and result["realtime_repeat"] == 2 and result["load"] == 0
    on_time = [run["realtime_on_time_fraction"] for run in result["runs"]]
    assert result["worst"]["realtime_on_time_fraction"] == min(on_time)
    assert result["worst"]["realtime_latency_p99_us"] == max(run["realtime_latency_p99_us"] for run in result["runs"])
    for run in result["runs"]:
        # at the plant: every one of its samples from the loop's closing is in its record, answered or not
        assert 0 < run["realtime_answered"] <= run["realtime_samples"] == 2000
        assert run["on_time_vs_floor_points"] == pytest.approx(
            100 * (run["realtime_on_time_fraction"] - run["floor_realtime_on_time_fraction"]))
    # the loop in one process of its own by default, the recorder in another, as `ros2 bag record` runs
    assert set(result["nodes"]) == {"rig", "pendulum_node+actuator_node+aofc_node+reference_node", "recorder_node"}
    for usage in result["nodes"].values():
        assert set(usage) == {"cpu_pct", "rss_mb"} and usage["rss_mb"] > 10  # every node measured while it ran
    assert 0.0 <= result["realtime_on_time_fraction"] <= 1.0
    # the floor ran beside the loop: its bare chain answered samples, its ring went round
    assert 0.0 < result["floor_realtime_on_time_fraction"] <= 1.0 and result["floor_realtime_latency_p99_us"] > 0
    assert result["floor_ring_steps_per_s"] > 0 and result["lockstep_processes_vs_ring"] > 0


def last_statuses(bag) -> dict[str, dict[str, str]]:
    """Each node's last /diagnostics status in a bag, as its key/value pairs."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from rig_bag import reader

    last = {}
    for _, _, message in reader.iter_messages(reader.read_info(bag), topics=["/diagnostics"]):
        for status in deserialize_message(message.data, DiagnosticArray).status:
            last[status.name] = {kv.key: kv.value for kv in status.values}
    return last


KEPT_TIME = 0.1
"""A realtime loop that missed at most this fraction of its ticks tracks as one that kept time does:
rms_vs_nominal 0.05-0.2 with 0-26 % missed, 0.44-0.80 only with 60-240 % missed (a machine at an eighth
to a quarter of this one's speed), 0.81 with none when the plant drops the voltages (2-s runs, 2026-12-24)."""


@pytest.mark.realtime
@pytest.mark.parametrize("layout", ["one process", "1", "4"])
def test_a_realtime_run_says_how_its_loop_kept_time(rig_exe, tmp_path, layout):
    """Its figures are the plant's own record, its metrics from the recorder's complete bag, its
    duration counted from the loop's closing: what was asked, however long the processes took.
    Deadline misses and watchdog trips: one count each, the same in the report, in the nodes'
    summary lines and in the bag's last statuses (the plant's, the amplifier's). A run whose loop
    fell behind says so, with its figures; its tracking is judged when its loop kept time (KEPT_TIME):
    on a machine too slow for the loop the plant's samples come late (tests pass at a quarter of
    this machine's speed: docs/architecture.md, "Machine speed")."""
    processes = [] if layout == "one process" else ["--processes", "--layout", layout]
    out = rig(rig_exe, "sim", "--mode", "realtime", *processes, "--duration", "2", "--json",
              "--record", str(tmp_path / "bag"), timeout=180)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    last = last_statuses(tmp_path / "bag")
    assert int(last["pendulum_node: plant"]["deadline_misses"]) == report["realtime_deadline_misses"]
    assert int(last["actuator_node: amplifier"]["watchdog_trips"]) == report["realtime_watchdog_trips"]
    if not processes:  # the nodes' summary lines are on rig's stderr
        assert f"deadline misses {report['realtime_deadline_misses']}," in next(
            line for line in out.stderr.splitlines() if "[pendulum_node]: finished:" in line)
        assert out.stderr.count(f"watchdog trips {report['realtime_watchdog_trips']}") == 1
    assert report["duration_s"] == 2.0 and report["realtime_samples"] == 2000
    assert 0 < report["realtime_answered"] <= 2000 and 0.0 <= report["realtime_on_time_fraction"] <= 1.0
    assert report["realtime_deadline_misses"] == round(2000 * (1 - report["realtime_on_time_fraction"]))
    assert report["realtime_latency_p50_us"] <= report["realtime_latency_p99_us"] <= report["realtime_latency_max_us"]
    assert report["messages"]["encoders"] >= 2000
    behind = sim.fell_behind(report)
    if behind is not None:  # the plant's samples took longer than their periods: the run says so
        assert f"rig sim: warning: {behind}" in out.stderr.splitlines()
        assert report["realtime_span_s"] > report["duration_s"] and math.isfinite(report["rms_vs_nominal"])
    if report["realtime_missed_ticks"] <= KEPT_TIME * report["realtime_samples"]:
        assert report["rms_vs_nominal"] < 0.5  # its voltages reached the plant: it tracks as the nominal loop does


def test_sim_through_the_graph_reports_the_headless_metrics(rig_exe):
    graph = json.loads(rig(rig_exe, "sim", "--mode", "lockstep", "--duration", "1", "--json").stdout)
    headless = json.loads(rig(rig_exe, "sim", "--headless", "--duration", "1", "--json").stdout)
    # every sample answered (a resent one twice: on a loaded host a step can take over 0.2 s)
    assert graph["mode"] == "lockstep" and graph["messages"]["motor/applied"] >= 1000
    for key in metrics.KEYS:
        assert graph[key] == headless[key], key


def test_sim_stops_cleanly_on_ctrl_c(rig_exe, processes):
    # if the test fails, the fixture ends rig and SIGKILLs what is left of its process group and
    # the node processes found below; paced, the run is still going at the SIGINT on a machine of any speed
    proc = processes.start([rig_exe, "sim", "--mode", "lockstep", "--processes", "--layout", "4", "--duration", "60",
                            "--real-time-factor", "1"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    children = []
    while time.monotonic() < deadline and len(children) < 4:  # wait until the four nodes run
        children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        time.sleep(0.05)
    processes.adopt(children)
    assert len(children) == 4
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err
    alive = [pid for pid in children if subprocess.run(["kill", "-0", pid], capture_output=True).returncode == 0]
    assert alive == []


def test_graph_runs_stay_on_this_host_unless_asked(rig_exe, monkeypatch):
    import argparse
    import os

    from aofc_rig.cli import main as cli
    from rig_common import dds

    env = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    out = run_process([rig_exe, "sim", "--mode", "lockstep", "--processes", "--duration", "0.1"], timeout=120,
                      env=env)
    assert out.returncode == 0, out.stderr
    assert f"domain {env['ROS_DOMAIN_ID']}, discovery LOCALHOST: this host only" in out.stderr
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE")
    monkeypatch.delenv(dds.PROFILES_ENV, raising=False)  # restored after the test, as the range
    cli.reach(argparse.Namespace(network=True))
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ  # --network leaves the ROS default
    cli.reach(argparse.Namespace(network=False))
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_sim_text_is_a_table_with_nested_rows_and_null_metrics_with_their_reason(rig_exe):
    out = rig(rig_exe, "sim", "--mode", "lockstep", "--duration", "0.2")
    assert out.returncode == 0, out.stderr
    rows = out.stdout.splitlines()
    assert "{" not in out.stdout and "nan" not in out.stdout
    assert rows[rows.index("messages") + 1].split() == ["encoders", "200"]  # nested: indented rows under the key
    ss_error = next(row for row in rows if row.startswith("ss_error"))
    assert ss_error.split(None, 1)[1] == "null (run shorter than one reference period plus a half-period)"


@pytest.mark.parametrize("args", [["sim", "--headless", "--duration", "0.1", "--json"],
                                  ["sim", "--headless", "--duration", "0.1"]])
def test_a_closed_stdout_ends_rig_quietly_with_the_shells_sigpipe_status(rig_exe, args):
    code, err = closed_pipe_run([rig_exe, *args])
    assert (code, err) == (141, "")


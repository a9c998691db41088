"""`rig bag replay-controller` on realtime bags: the replay answers what the live controller
answered, paired by stamp, and skips the samples it never answered (in realtime it reads only the
newest sample). A bag a realtime run recorded, and bags written here by a controller stepped as a
live one leaves them (deterministic: which samples it skipped, and which reference it used for
each, are chosen). The lockstep cases: tests/graph/test_bag.py."""
import json
import math
import sys
from pathlib import Path

import pytest
import yaml

from aofc_controller import controller as ctl
from aofc_controller.params import ControllerParams
from aofc_rig.cli import main as cli
from rig_bag.bag import BagWriter, TopicInfo
from rig_common import messages, topics
from support import run_process

BIN = Path(sys.executable).parent
LOOP = (topics.ENCODERS, topics.REFERENCE, topics.COMMAND, topics.INTERNALS_TOPIC)
EPOCH_NS = 1_797_227_355_000_000_000
"""Where the written bags' stamps start, as a realtime run's do: the wall clock."""
MS = 1_000_000


def params_file(path: Path, values: dict) -> Path:
    path.write_text(yaml.safe_dump({"aofc_node": {"ros__parameters": values}}))
    return path


# -- a bag a realtime run recorded

@pytest.fixture(scope="module")
def realtime_run(tmp_path_factory) -> tuple[Path, dict]:
    """3 s of the proposed scenario in realtime, the nodes in a process, recorded by a recorder of
    its own; a faulty link drops 5 % of the samples before the controller, which therefore never
    answers them (the bag has them all). The bag, and the run's metrics as `rig sim --json` gives them."""
    bag = tmp_path_factory.mktemp("replay") / "realtime"
    done = run_process([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--duration", "3",
                        "--record", str(bag), "--fault-topic", "encoders", "--drop", "0.05", "--fault-seed", "3",
                        "--json"], timeout=300)
    assert done.returncode == 0, done.stderr
    return bag, json.loads(done.stdout)


def rig_replay(*args) -> tuple[int, dict]:
    """`rig bag replay-controller ... --json`: (exit status, the result)."""
    done = run_process([str(BIN / "rig"), "bag", "replay-controller", *map(str, args), "--json"], timeout=300)
    assert done.returncode in (0, 1), done.stderr
    return done.returncode, json.loads(done.stdout)


@pytest.mark.realtime
def test_a_realtime_bag_replays_identically_and_not_once_a_gain_is_changed(realtime_run, tmp_path):
    """Every answer the plant had is in the bag and replayed, and every sample of the bag is either
    replayed or skipped, at any machine speed (how many the controller answered is the speed's)."""
    realtime_bag, report = realtime_run
    code, same = rig_replay(realtime_bag)
    assert code == 0 and same["identical"] and same["params_source"] == "bag", same
    assert same["skipped"] >= 50 and same["unpaired"] == 0, same  # the 5 % dropped at least
    assert report["realtime_answered"] <= same["compared"] == report["messages"]["motor/command"], (report, same)
    assert same["compared"] + same["skipped"] == report["messages"]["encoders"], (report, same)
    assert same["starts_at_initial_state"] is True
    info = run_process([str(BIN / "rig"), "bag", "info", str(realtime_bag), "--json"], timeout=120)
    recorded = json.loads(info.stdout)["parameters"]["/aofc_node"]["initial"]
    code, as_file = rig_replay(realtime_bag, "--params", params_file(tmp_path / "same.yaml", recorded))
    assert code == 0 and as_file["params_source"] == "file" and as_file["compared"] == same["compared"]
    changed = params_file(tmp_path / "gamma_m.yaml", {**recorded, "gamma_m": 2 * recorded["gamma_m"]})
    code, different = rig_replay(realtime_bag, "--params", changed)
    assert code == 1 and not different["identical"] and different["differing"] > 0, different
    assert (different["compared"], different["skipped"]) == (same["compared"], same["skipped"])


# -- bags written by a controller stepped here as a live one

SKIPPED = 7
"""Every 7th sample (the 4th of each 7) is never answered."""
AHEAD = 5
"""Every 5th sample is answered with the reference stamped after it (it reached the controller
first): the one the latest reference stamped at or before the sample is not."""


def live_bag(path: Path, ticks: int = 700, lost: tuple[int, ...] = (), internals: bool = True) -> int:
    """A realtime bag as a live controller with the defaults leaves it: each reference stamped
    0.4 ms before its sample, each command and its internals recorded 2 ms after it; ``lost``: the
    samples (tick numbers) the recorder lost. Returns how many samples were never answered."""
    loop = LOOP if internals else LOOP[:3]
    layouts = {t.name: messages.layout(t) for t in loop}
    controller = ctl.Controller(ControllerParams())
    state = controller.initial_state()
    rows, skipped = [], 0
    for k in range(ticks):
        t, y = EPOCH_NS + k * MS, 0.8 * math.sin(k / 55)
        rows.append((t - 400_000, topics.REFERENCE, t - 400_000, [math.sin(k / 40)]))
        if k not in lost:
            rows.append((t, topics.ENCODERS, t, [0.0, 0.0, y]))
        if k % SKIPPED == 3:
            skipped += 1
            continue
        y_d = math.sin((k + (k % AHEAD == 0)) / 40)
        out, update = ctl.output(controller, state, y, y_d)
        state = ctl.advance(controller, state, out, update)
        rows.append((t + 2 * MS, topics.COMMAND, t, [out.u]))
        rows.append((t + 2 * MS, topics.INTERNALS_TOPIC, t, [out.u_lc, out.u_dc, out.u_nn, out.y_m, out.e_1,
                                                               *out.e_hat, y_d]))
    writer = BagWriter(path, [TopicInfo.of("/" + t.name, t.type_name, t.qos) for t in loop])
    for log_ns, topic, stamp, values in sorted(rows, key=lambda row: row[0]):
        if topic.name in layouts:
            writer.write("/" + topic.name, layouts[topic.name].encode(stamp, values), log_ns, stamp)
    writer.close()
    return skipped


def test_the_replay_answers_only_what_was_answered_with_the_reference_that_was_used(tmp_path, capsys):
    """Deterministic: the skipped samples and the references stamped after their samples are chosen."""
    skipped = live_bag(tmp_path / "live")
    assert cli.main(["bag", "replay-controller", str(tmp_path / "live")]) == 0
    assert capsys.readouterr().out.strip() == (f"identical: {700 - skipped} commands, {skipped} samples skipped "
                                               "(never answered) (parameters: defaults)")
    for gain in ("gamma_m", "c_gain"):  # the NN's, and C(s)'s
        changed = params_file(tmp_path / f"{gain}.yaml", {gain: 2 * getattr(ControllerParams(), gain)})
        assert cli.main(["bag", "replay-controller", str(tmp_path / "live"), "--params", str(changed), "--json"]) == 1
        result = json.loads(capsys.readouterr().out)
        assert result["differing"] > 0 and result["skipped"] == skipped, (gain, result)


def test_without_internals_the_reference_a_sample_came_after_is_not_known(tmp_path, capsys):
    """The internals record which reference each answer used; without them the latest stamped at
    or before the sample is taken, which here is not the one of every 5th sample."""
    live_bag(tmp_path / "bare", internals=False)
    assert cli.main(["bag", "replay-controller", str(tmp_path / "bare"), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["starts_at_initial_state"] is None and result["first_difference_after_start_s"] == 0.0


def test_an_answered_sample_the_bag_lost_is_named(tmp_path, capsys):
    skipped = live_bag(tmp_path / "lossy", lost=(200,))
    assert cli.main(["bag", "replay-controller", str(tmp_path / "lossy")]) == 1
    out = capsys.readouterr().out.strip()
    assert out.startswith("different: ") and ", first at t = 0.201 s after the bag's first sample" in out
    assert f"{skipped} samples skipped (never answered), 1 commands not replayed (their sample or reference " \
           "is not in the bag)" in out


@pytest.mark.realtime
def test_a_realtime_bags_trajectory_has_the_runs_metrics(realtime_run, tmp_path):
    """`rig bag export --trajectory` rebuilds the run `rig sim` computed its metrics from (the
    recorder's bag is a realtime process run's record): the same metrics, exactly."""
    import numpy as np
    from pyarrow import parquet

    from aofc_experiments import metrics
    from aofc_experiments.report import json_safe
    from aofc_experiments.trajectory import COLUMNS, Trajectory
    from aofc_rig import sim
    from aofc_rig.export import TRAJECTORY_FILE, recorded_scenario
    from rig_bag import reader

    bag, report = realtime_run
    out = tmp_path / "out"
    done = run_process([str(BIN / "rig"), "bag", "export", str(bag), "--out", str(out), "--trajectory",
                        "--format", "parquet"], timeout=300)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    table = parquet.read_table(out / f"{TRAJECTORY_FILE}.parquet").to_pydict()
    traj = Trajectory(recorded_scenario(reader.read_info(bag))[0], {c: np.array(table[c]) for c in COLUMNS})
    # the answered samples: those the plant had answers to, not the dropped ones (never answered)
    assert report["realtime_answered"] <= len(traj) == report["messages"]["motor/command"] < report["realtime_samples"]
    assert done.stdout == f"wrote {out / TRAJECTORY_FILE}.parquet ({len(traj)} samples)\n"
    computed = json_safe(metrics.compute(traj, sim.nominal_for(traj)))
    assert computed == {name: report[name] for name in computed}

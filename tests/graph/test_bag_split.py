"""A recorded run's bag, compressed and split (by duration with zstd_fast, by size with lz4), read
as one bag: every record decoded by rosbags (a reader this project did not write) with the counts
of `rig bag info`, each file starting with every node's parameters, and `rig bag export`,
`--trajectory` and `replay-controller` giving what they give for the same messages in one file
(bags written message by message: tests/unit/test_bag_storage.py)."""
import json

import pytest
from mcap.reader import make_reader
from pyarrow import csv
from test_bag import rewrite

from aofc_experiments import scenarios
from aofc_rig.cli import main as cli
from aofc_rig.graph import run as graph
from rig_bag import parameter_log, reader
from support import assert_strictly_readable

RUN_S = 3.0


@pytest.fixture(scope="module")
def split_bags(tmp_path_factory):
    """{preset: bag} of two 3-s lockstep runs: zstd_fast split every second (three files), lz4 split
    at 200 kB (at least two at any machine speed: the open chunk's bytes count before a flush
    writes them; about 350 kB in lz4 in all)."""
    where = tmp_path_factory.mktemp("split")
    storages = {"zstd_fast": {"max_bag_duration": 1}, "lz4": {"storage_preset_profile": "lz4", "max_bag_size": 200_000}}
    bags = {}
    for preset, storage in storages.items():
        bags[preset] = where / preset
        graph.run(scenarios.get("proposed"), "lockstep", RUN_S, record=bags[preset], storage=storage)
    return bags


@pytest.mark.parametrize("preset", ["zstd_fast", "lz4"])
def test_a_split_compressed_bag_decodes_record_by_record_with_rig_bag_infos_counts(split_bags, preset, capsys):
    bag = split_bags[preset]
    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 3 if preset == "zstd_fast" else len(files) >= 2, files
    for mcap in files:
        with open(mcap, "rb") as f:
            assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {preset[:4]}
    counts = assert_strictly_readable(bag)  # rosbags opens the split bag as one, through its metadata.yaml
    assert counts["/encoders"] == 3000 == counts["/motor/command"]
    assert cli.main(["bag", "info", str(bag), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["files"] == [str(f) for f in reader.read_info(bag).files] and len(summary["files"]) == len(files)
    assert {t["name"]: t["count"] for t in summary["topics"] if t["count"]} == counts


def test_every_file_starts_with_every_nodes_parameters(split_bags):
    bag = split_bags["zstd_fast"]
    whole = parameter_log.parameters_in(reader.read_info(bag))
    assert {"/pendulum_node", "/actuator_node", "/aofc_node", "/reference_node"} <= set(whole)
    assert all(not record.changes for record in whole.values())  # a restatement is no change
    known: set[str] = set()
    for mcap in reader.read_info(bag).files:
        alone = {node: record.initial for node, record in parameter_log.parameters_in(reader.read_info(mcap)).items()}
        # the loop's nodes in every file; a later file restates every node an earlier one knew (an
        # observer such as rig's probe may be discovered during a file, and first appear in it or after)
        assert {"/pendulum_node", "/actuator_node", "/aofc_node", "/reference_node"} | known <= set(alone), mcap.name
        assert all(values == whole[node].initial for node, values in alone.items()), mcap.name
        known |= set(alone)


def test_the_export_of_a_split_bag_is_the_one_file_bags_row_for_row(split_bags, tmp_path):
    bag = split_bags["zstd_fast"]
    single = rewrite(bag, tmp_path / "single")  # the same messages in one file
    assert len(reader.read_info(single).files) == 1
    for name in (bag, single):
        assert cli.main(["bag", "export", str(name), "--out", str(tmp_path / f"out_{name.name}")]) == 0
    tables = sorted(p.relative_to(tmp_path / "out_single") for p in (tmp_path / "out_single").rglob("*.csv"))
    assert len(tables) == len(reader.read_info(bag).topics)
    for table in tables:
        split = csv.read_csv(tmp_path / f"out_{bag.name}" / table).to_pylist()
        assert split == csv.read_csv(tmp_path / "out_single" / table).to_pylist(), table
        assert split, table


def test_the_trajectory_and_the_replay_of_a_split_bag_are_the_one_file_bags(split_bags, tmp_path, capsys):
    bag = split_bags["zstd_fast"]
    single = rewrite(bag, tmp_path / "single")
    for name in (bag, single):
        assert cli.main(["bag", "export", str(name), "--out", str(tmp_path / f"t_{name.name}"), "--trajectory"]) == 0
    trajectories = [csv.read_csv(tmp_path / f"t_{name.name}" / "trajectory.csv").to_pydict() for name in (bag, single)]
    assert trajectories[0] == trajectories[1] and len(trajectories[0]["t"]) == 3000
    capsys.readouterr()
    assert cli.main(["bag", "replay-controller", str(bag)]) == 0
    assert capsys.readouterr().out.strip() == "identical: 3000 commands (parameters: bag)"

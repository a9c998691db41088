"""How bags are stored: chunk compression by storage preset, splitting by size and by duration
with rosbag2's file names and metadata.yaml, a split bag read as one (by rig and by rosbags, a
reader this project did not write), and its bad input: a missing file, a truncated compressed
chunk, a compression no reader here knows. Bags written here, message by message (a recorded
run's split bag: tests/graph/test_bag_split.py)."""
import yaml
from mcap.reader import make_reader

from aofc_rig.cli import main as cli
from rig_bag import reader
from rig_bag.bag import SIZE_CHECK_EVERY, BagWriter, TopicInfo
from rig_bag.storage import PRESETS
from rig_common import messages, topics
from support import assert_strictly_readable

MS = 1_000_000
ENCODERS = messages.layout(topics.ENCODERS)


def encoders_bag(path, count: int, **storage) -> BagWriter:
    """/encoders at 1 kHz from t = 0, ``count`` samples, flushed every 100 (a chunk each)."""
    writer = BagWriter(path, [TopicInfo.of("/encoders", topics.ENCODERS.type_name, topics.ENCODERS.qos)], **storage)
    for k in range(count):
        writer.write("/encoders", ENCODERS.encode(k * MS, (0.0, 0.5 * k, float(k))), k * MS, k * MS)
        if k % 100 == 99:
            writer.flush()
    writer.close()
    return writer


def file_counts(bag) -> dict[str, int]:
    counts = {}
    for mcap in sorted(bag.glob("*.mcap")):
        with open(mcap, "rb") as f:
            counts[mcap.name] = make_reader(f).get_summary().statistics.message_count
    return counts


def test_each_preset_compresses_its_chunks_and_rosbags_reads_them(tmp_path):
    expected = {"none": "", "lz4": "lz4", "zstd_fast": "zstd"}
    assert set(expected) == set(PRESETS)
    sizes = {}
    for preset, compression in expected.items():
        bag = tmp_path / preset
        encoders_bag(bag, 1000, preset=preset)
        with open(bag / f"{preset}_0.mcap", "rb") as f:
            assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {compression}
        assert assert_strictly_readable(bag) == {"/encoders": 1000}
        sizes[preset] = (bag / f"{preset}_0.mcap").stat().st_size
    assert sizes["zstd_fast"] < sizes["none"] and sizes["lz4"] < sizes["none"]


def test_a_bag_split_by_duration_has_rosbag2s_files_and_metadata_and_reads_as_one(tmp_path):
    bag = tmp_path / "split"
    encoders_bag(bag, 3500, max_bag_duration_s=1)
    names = [f"split_{i}.mcap" for i in range(4)]
    assert file_counts(bag) == dict(zip(names, (1000, 1000, 1000, 500), strict=True))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == names and meta["message_count"] == 3500
    assert [(f["path"], f["starting_time"]["nanoseconds_since_epoch"], f["duration"]["nanoseconds"],
             f["message_count"]) for f in meta["files"]] == [(name, i * 1000 * MS, (999 if i < 3 else 499) * MS,
                                                              1000 if i < 3 else 500) for i, name in enumerate(names)]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 0 and meta["duration"]["nanoseconds"] == 3499 * MS
    info = reader.read_info(bag)
    assert [f.name for f in info.files] == names and info.message_count == 3500
    assert (info.start_ns, info.end_ns) == (0, 3499 * MS)
    stamps = [message.log_time for _, _, message in reader.iter_messages(info)]
    assert stamps == [k * MS for k in range(3500)]  # across the files, in order, none twice
    assert assert_strictly_readable(bag) == {"/encoders": 3500}


def test_a_bag_split_by_size_starts_a_file_once_the_open_one_holds_that_many_bytes(tmp_path):
    bag = tmp_path / "sized"
    limit = 20_000
    encoders_bag(bag, 3000, preset="none", max_bag_size=limit)
    sizes = [f.stat().st_size for f in sorted(bag.glob("*.mcap"), key=lambda f: int(f.stem.rpartition("_")[2]))]
    assert len(sizes) >= 3
    assert all(size >= limit for size in sizes[:-1])
    assert sum(file_counts(bag).values()) == 3000 == reader.read_info(bag).message_count
    assert assert_strictly_readable(bag) == {"/encoders": 3000}
    # a file goes past the limit by less than SIZE_CHECK_EVERY messages and the open chunk
    assert max(sizes) < limit + (SIZE_CHECK_EVERY + 100) * 200


def test_a_missing_file_of_a_split_bag_is_named_and_the_rest_read(tmp_path, capsys):
    bag = tmp_path / "holed"
    encoders_bag(bag, 3000, max_bag_duration_s=1)
    (bag / "holed_1.mcap").unlink()
    assert cli.main(["bag", "info", str(bag), "--json"]) == 0
    out, err = capsys.readouterr()
    assert "holed_1.mcap" in err and len(err.strip().splitlines()) == 1
    summary = yaml.safe_load(out)
    assert summary["messages"] == 2000 and summary["missing"] == [str(bag / "holed_1.mcap")]
    assert cli.main(["bag", "export", str(bag), "--out", str(tmp_path / "out")]) == 0
    assert "holed_1.mcap" in capsys.readouterr().err
    rows = (tmp_path / "out" / "encoders.csv").read_text().splitlines()
    assert len(rows) == 1 + 2000
    for name in ("holed_0.mcap", "holed_2.mcap"):
        (bag / name).unlink()
    assert cli.main(["bag", "info", str(bag)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "none of them is there" in err


def truncate_in_third_chunk(mcap) -> None:
    with open(mcap, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    third = sorted(chunks, key=lambda c: c.chunk_start_offset)[2]
    data = mcap.read_bytes()
    mcap.write_bytes(data[:third.chunk_start_offset + third.chunk_length // 2])


def test_recover_keeps_the_whole_compressed_chunks_before_a_truncated_one(tmp_path, capsys):
    bag = tmp_path / "cut"
    encoders_bag(bag, 1000)  # zstd_fast, a chunk every 100 messages
    truncate_in_third_chunk(bag / "cut_0.mcap")
    assert cli.main(["bag", "info", str(bag)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    recovered = reader.recover(bag, tmp_path / "recovered")
    stamps = [message.log_time for _, _, message in reader.iter_messages(recovered)]
    assert stamps == [k * MS for k in range(200)]


def test_recover_rebuilds_a_split_bag_with_one_damaged_file_among_several(tmp_path):
    bag = tmp_path / "several"
    encoders_bag(bag, 3000, max_bag_duration_s=1)
    truncate_in_third_chunk(bag / "several_1.mcap")
    recovered = reader.recover(bag, tmp_path / "rebuilt")
    assert [f.name for f in recovered.files] == [f"rebuilt_{i}.mcap" for i in range(3)]
    assert file_counts(tmp_path / "rebuilt") == {"rebuilt_0.mcap": 1000, "rebuilt_1.mcap": 200,
                                                 "rebuilt_2.mcap": 1000}
    stamps = [message.log_time for _, _, message in reader.iter_messages(recovered)]
    assert stamps == [k * MS for k in (*range(1200), *range(2000, 3000))]
    assert_strictly_readable(tmp_path / "rebuilt")


def test_a_killed_split_recording_is_refused_until_recover_rebuilds_its_open_file_too(tmp_path, capsys):
    bag = tmp_path / "killed"
    writer = BagWriter(bag, [TopicInfo.of("/encoders", topics.ENCODERS.type_name, topics.ENCODERS.qos)],
                       max_bag_duration_s=1)
    for k in range(2500):  # then killed: the open file (the third) has no summary, metadata.yaml lists two
        writer.write("/encoders", ENCODERS.encode(k * MS, (0.0, 0.0, float(k))), k * MS, k * MS)
    writer.flush()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["killed_0.mcap", "killed_1.mcap"]
    assert cli.main(["bag", "info", str(bag)]) == 2
    err = capsys.readouterr().err
    assert "killed_2.mcap" in err and "recover" in err and len(err.strip().splitlines()) == 1
    recovered = reader.recover(bag, tmp_path / "rebuilt")
    assert [message.log_time for _, _, message in reader.iter_messages(recovered)] == [k * MS for k in range(2500)]


def test_a_compression_rig_does_not_read_is_one_line_and_exit_2(tmp_path, capsys):
    bag = tmp_path / "foreign"
    encoders_bag(bag, 100)
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    meta["rosbag2_bagfile_information"].update(compression_format="bz2", compression_mode="file")
    meta_path.write_text(yaml.safe_dump(meta))
    for args in (["bag", "info", str(bag)], ["bag", "export", str(bag), "--out", str(tmp_path / "out")],
                 ["bag", "recover", str(bag), str(tmp_path / "re")], ["bag", "replay-controller", str(bag)]):
        assert cli.main(args) == 2, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "'bz2'" in err and "Traceback" not in err, err


def test_a_parameter_restated_at_a_files_start_is_no_change_unless_its_value_differs():
    from rig_bag.parameter_log import NodeParameters

    record = NodeParameters()
    record.declare(0, {"gamma_m": 1.0})
    record.changes.append((5, "gamma_m", 2.0))  # set while the first file was open
    record.restate(10, {"gamma_m": 2.0})  # the second file's start: the value in force, restated
    record.restate(20, {"gamma_m": 3.0})  # a third file's: a change the bag lacks the event of
    assert record.initial == {"gamma_m": 1.0} and record.restarts == []
    assert record.changes == [(5, "gamma_m", 2.0), (20, "gamma_m", 3.0)]
    assert record.at(15) == {"gamma_m": 2.0}
    record.declare(30, {"gamma_m": 0.5})  # declared again within a file: a new process of the node
    assert record.restarts == [(30, {"gamma_m": 0.5})] and record.at(30) == {"gamma_m": 0.5}


def test_a_split_by_size_counts_the_open_chunk_before_it_reaches_the_file(tmp_path):
    """No flush, and less than a chunk in all: the split by size must not wait for a chunk to reach
    the file (it did, for the recorder's wall-clock flushes: one file where the run was fast)."""
    bag = tmp_path / "sized"
    writer = BagWriter(bag, [TopicInfo.of("/encoders", topics.ENCODERS.type_name, topics.ENCODERS.qos)],
                       max_bag_size=20_000)
    for k in range(8 * SIZE_CHECK_EVERY):
        writer.write("/encoders", ENCODERS.encode(k * MS, (0.0, 0.5 * k, float(k))), k * MS, k * MS)
    writer.close()
    assert len(reader.read_info(bag).files) >= 4

"""`rig bag export`'s peak memory does not grow with a bag's length where a topic's columns change
(/diagnostics): its rows wait in a temporary file, not in memory, until its columns are known
(rig_bag.tables.SPILL_ROWS). Held in memory, the hour's soak bag (19,031 /diagnostics messages of
37-71 columns) took the Parquet export to 335 MB, against 229 MB for 2 M loop messages. Each export
is measured as a process of its own (aofc_rig.bench.bags.measured). Every tool on long synthetic
bags: `make bench-bags` (docs/bags.md, "Memory and speed")."""
import sys
from pathlib import Path

import pytest
from pyarrow import parquet

from aofc_rig.bench.bags import NODES, measured, node_status
from rig_bag.bag import BagWriter, TopicInfo
from rig_common import topics

RIG = str(Path(sys.executable).parent / "rig")
SHORT, LONG = 2_000, 40_000
"""/diagnostics messages of the two bags: held whole, the long one's 38,000 more rows of 65 columns
(about 9 kB each as Python objects) would be some 340 MB more."""
GROWTH_LIMIT_MB = 60


def diagnostics_bag(path: Path, count: int) -> Path:
    """``count`` node statuses, as the rig's five nodes publish them every second."""
    writer = BagWriter(path, [TopicInfo.of(topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.type_name,
                                           topics.DIAGNOSTICS.qos)])
    for k in range(count):
        t = (k // len(NODES) + 1) * 10**9 + k
        writer.write(topics.DIAGNOSTICS.name, node_status(NODES[k % len(NODES)], k // len(NODES)), t, t)
    writer.close()
    return path


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_export_s_peak_memory_does_not_grow_with_the_rows_of_a_topic_whose_columns_change(tmp_path, fmt):
    peak = {}
    for count in (SHORT, LONG):
        bag = diagnostics_bag(tmp_path / f"bag{count}", count)
        out = tmp_path / f"out{count}"
        wall, peak[count], status = measured([RIG, "bag", "export", str(bag), "--out", str(out), "--format", fmt])
        assert status == 0, f"rig bag export exit {status}"
        written = out / f"diagnostics.{fmt}"
        if fmt == "parquet":
            table = parquet.read_table(written)
            assert table.num_rows == count and table.column("status[0].values[29].value")[-1].as_py() == \
                str((count - 1) // len(NODES) * 29)
        else:
            assert sum(1 for _ in written.open()) == count + 1  # the header and a line a message
    print(f"\nrig bag export --format {fmt}, peak RSS: {SHORT} statuses {peak[SHORT]:.0f} MB, "
          f"{LONG} statuses {peak[LONG]:.0f} MB")
    assert peak[LONG] - peak[SHORT] < GROWTH_LIMIT_MB, peak

"""What `rig bench --soak --record` measures of each bag tool (aofc_rig.bench.bags.measured)."""
import sys

import numpy as np

from aofc_rig.bench.bags import measured


def test_a_tools_peak_rss_is_its_own_not_the_bench_processes():
    """Linux counts a child's peak RSS from the resident size of the process that forked it: the
    hour's soak, its bench process holding 9.5 GB, read 9,493 MB for every tool."""
    held = np.ones(400 * 2**20 // 8)  # this process: 400 MB more, resident
    touch_100_mb = "x = bytearray(100 * 2**20); x[::4096] = b'1' * len(x[::4096])"
    wall, rss_mb, status = measured([sys.executable, "-c", touch_100_mb])
    assert status == 0 and wall > 0
    assert 100 <= rss_mb < 100 + 150, rss_mb  # its 100 MB and an interpreter, not the 400 MB held here
    assert held.sum() == len(held)

"""The platform's floor (aofc_rig.bench.floor): three bare processes, the loop's hops, no computation."""

import numpy as np
import pytest

from aofc_rig.bench import floor
from support import assert_no_child_processes


def test_the_ring_goes_round_exactly_the_steps_asked():
    result = floor.measure("ring", 300)
    assert result["steps"] == 300 and result["wall_s"] > 0
    assert_no_child_processes()


@pytest.mark.realtime
def test_the_chain_records_every_sample_as_the_plant_does():
    latency = np.asarray(floor.measure("chain", 300)["latency_us"])
    assert len(latency) == 300  # one entry per sample: its latency, or -1 when no answer came
    answered = latency[latency >= 0]
    assert len(answered) > 0 and np.all(answered > 0)
    assert_no_child_processes()

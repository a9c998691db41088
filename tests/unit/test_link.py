"""The faulty link (pendulum_sim.link) that fault_node puts on a topic: drops, delays, order.
Faults in running graphs: tests/graph/test_lost_samples.py, tests/system/test_faults.py."""


def test_the_link_drops_delays_and_keeps_order():
    from pendulum_sim.link import Link, LinkParams

    lossy = Link(LinkParams(drop=0.2, seed=4))
    for k in range(10_000):
        lossy.send(k, k)
    delivered = lossy.due(10_000)
    assert delivered == sorted(delivered) and lossy.dropped == 10_000 - len(delivered)
    assert 0.18 < lossy.dropped / 10_000 < 0.22  # binomial: sd 0.004
    again = Link(LinkParams(drop=0.2, seed=4))
    for k in range(10_000):
        again.send(k, k)
    assert again.due(10_000) == delivered  # a pure function of the seed

    late = Link(LinkParams(delay_ms=2.0, jitter_ms=1.0, pass_first=1))
    late.send(0, "first")  # let through untouched
    late.send(0, "a")
    late.send(100, "b")
    assert late.due(0) == ["first"] and late.due(1_999_999) == []
    assert late.due(3_000_100) == ["a", "b"]

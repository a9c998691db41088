"""The in-process hand-off (rig_common.handoff): a reader in the writer's process gets each message
once, after the publishing callback has returned, in order; a DDS reader beside it gets them all as
before; the graph still lists every subscription; RIG_HANDOFF=off sends them all through DDS."""

import dataclasses
from contextlib import contextmanager
from typing import Callable, Iterator

import pytest
from rclpy.node import Node

from rig_common import handoff, messages, runtime, topics

STEPS = 200


def _stamps(count: int) -> list[int]:
    return [(k + 1) * 1_000_000 for k in range(count)]


class _Talker(handoff.ScopedTimers, Node):
    """A writer of /encoders whose timer publishes one message a tick."""

    def __init__(self, steps: int = STEPS) -> None:
        super().__init__("handoff_talker")
        self.steps = steps
        self.writer = messages.JointStateWriter(self, topics.ENCODERS)
        self.sent: list[int] = []
        """Stamps published, each appended after its publish: a reader that sees its own, the
        callback's end came before the delivery."""
        self._timer = self.create_timer(0.0, self._tick, autostart=False)

    def start(self) -> None:
        self._timer.reset()

    def _tick(self) -> None:
        if len(self.sent) == self.steps:
            return self._timer.cancel()
        ns = (len(self.sent) + 1) * 1_000_000
        self.writer.publish(ns, (0.0, 0.0, 0.001 * ns))
        self.sent.append(ns)


@contextmanager
def _spun(*nodes: Node) -> Iterator:
    """An executor spinning ``nodes``; on the way out the nodes leave the hand-off and are destroyed."""
    executor = runtime.make_executor()
    try:
        for node in nodes:
            executor.add_node(node)
        yield executor
    finally:
        executor.shutdown()
        for node in nodes:
            handoff.HANDOFF.forget(node)
            node.destroy_node()


def _dds_reader(node: Node, received: Callable[[bytes], None]):
    """A plain raw subscription to /encoders: a reader of DDS, as one in another process is."""
    return node.create_subscription(topics.ENCODERS.msg_type, topics.ENCODERS.name, received, topics.RECORDER_QOS,
                                    raw=True)


@pytest.fixture(params=["on", "off"])
def handoff_choice(request, monkeypatch):
    monkeypatch.setenv(handoff.HANDOFF_ENV, request.param)
    return request.param


def test_a_reader_in_the_writers_process_gets_each_message_once_and_a_dds_reader_all(ros, handoff_choice):
    talker, listener = _Talker(), Node("handoff_listener")
    inside, outside = [], []

    def heard(ns: int, values) -> None:
        assert ns in talker.sent, "delivered inside the publishing callback"
        if handoff_choice == "on":
            assert talker.sent[-1] == ns, "not delivered as its callback returned"
        inside.append(ns)
    subscription = messages.subscribe(listener, topics.ENCODERS, heard, lambda reason: pytest.fail(reason))
    _dds_reader(listener, outside.append)
    with _spun(talker, listener) as executor:
        assert runtime.spin_until(executor, lambda: talker.writer.subscribers() == 2, 30.0)
        assert talker.count_subscribers(topics.ENCODERS.name) == 2  # the graph lists the handed-off one too
        talker.start()
        assert runtime.spin_until(executor, lambda: len(inside) == len(outside) == STEPS, 30.0), \
            (len(inside), len(outside))
        runtime.spin_until(executor, lambda: False, 0.1)  # nothing more comes: no copy through DDS
        assert inside == _stamps(STEPS)
        assert [messages.layout(topics.ENCODERS).read(raw)[0] for raw in outside] == _stamps(STEPS)
        assert handoff.HANDOFF.detached(subscription) == (handoff_choice == "on")


def test_a_reader_of_the_writers_layout_takes_floats_in_a_tuple_and_any_other_the_bytes_dds_carries(ros):
    """A value reader gets what the bytes would give it (Python floats, though numpy's were published),
    in a tuple no reader can change; a bytes reader here (a recorder's) and one of other names (which
    refuses them) get the bytes a DDS reader gets, serialized once."""
    import numpy as np

    talker, listener = _Talker(steps=0), Node("handoff_listener")
    values, raws, outside, refused = [], [], [], []
    messages.subscribe(listener, topics.ENCODERS, lambda ns, v: values.append((ns, v)), pytest.fail)
    handoff.subscribe(listener, topics.ENCODERS.msg_type, topics.ENCODERS.name, raws.append, topics.RECORDER_QOS)
    other = dataclasses.replace(topics.ENCODERS, names=("a", "b", "c"))
    messages.subscribe(listener, other, lambda ns, v: pytest.fail("took another layout's values"), refused.append)
    _dds_reader(listener, outside.append)
    with _spun(talker, listener) as executor:
        assert runtime.spin_until(executor, lambda: talker.writer.subscribers() == 4, 30.0)
        talker.writer.publish(10**6, np.array([0.5, -0.25, 1e-3]))
        assert runtime.spin_until(executor, lambda: values and raws and outside and refused, 30.0)
        ns, taken = values[0]
        assert ns == 10**6 and type(taken) is tuple and [type(v) for v in taken] == [float] * 3
        assert taken == (0.5, -0.25, 1e-3)
        assert raws == outside and messages.layout(topics.ENCODERS).read(raws[0]) == values[0]
        assert "expected names ['a', 'b', 'c']" in refused[0]


def test_a_reader_hears_dds_again_once_its_writer_here_has_gone(ros):
    """No copy of a handed-off message comes again from the reader's DDS history."""
    talker, other, listener = _Talker(), Node("other_talker"), Node("handoff_listener")
    heard = []
    subscription = messages.subscribe(listener, topics.ENCODERS, lambda ns, v: heard.append(ns), lambda r: None)
    _dds_reader(listener, lambda raw: None)  # so that the talker also sends by DDS
    with _spun(talker, other, listener) as executor:
        assert handoff.HANDOFF.detached(subscription)
        assert runtime.spin_until(executor, lambda: talker.writer.subscribers() == 2, 30.0)
        talker.start()
        assert runtime.spin_until(executor, lambda: len(heard) == STEPS, 30.0)
        handoff.HANDOFF.forget(talker)  # what a rig node's destroy_node does first
        assert not handoff.HANDOFF.detached(subscription)
        late = other.create_publisher(topics.ENCODERS.msg_type, topics.ENCODERS.name, topics.ENCODERS.qos)
        assert runtime.spin_until(executor, lambda: late.get_subscription_count() == 2, 30.0)
        late.publish(messages.layout(topics.ENCODERS).encode(10**9, (0.0, 0.0, 1.0)))
        assert runtime.spin_until(executor, lambda: len(heard) == STEPS + 1, 30.0)
        runtime.spin_until(executor, lambda: False, 0.1)
        assert heard == [*_stamps(STEPS), 10**9]


def test_a_writer_sending_through_dds_too_has_its_messages_acknowledged_past_a_full_history(ros):
    """A handed-off reader's DDS history fills with copies while an outside reader exists; past Fast
    DDS's 5,000 samples a full one acknowledges nothing more, and the run's last wait for
    acknowledgments (runtime.wait_for_readers) would last its whole timeout (seen: 5 s at the end of
    every recorded 20-s run). The writer empties it every handoff.DISCARD_EVERY messages."""
    steps = 6 * handoff.DISCARD_EVERY
    talker, listener = _Talker(steps), Node("handoff_listener")
    inside, outside = [], []
    messages.subscribe(listener, topics.ENCODERS, lambda ns, v: inside.append(ns), lambda r: None,
                       topics.RECORDER_QOS)
    _dds_reader(listener, outside.append)
    with _spun(talker, listener) as executor:
        assert runtime.spin_until(executor, lambda: talker.writer.subscribers() == 2, 30.0)
        talker.start()
        assert runtime.spin_until(executor, lambda: len(inside) == len(outside) == steps, 60.0)
        assert runtime.wait_for_readers(talker.publishers)


def test_a_message_published_outside_any_callback_comes_once_the_executor_runs(ros):
    talker, listener = _Talker(), Node("handoff_listener")
    heard = []
    messages.subscribe(listener, topics.ENCODERS, lambda ns, v: heard.append(ns), lambda r: None)
    with _spun(talker, listener) as executor:
        talker.writer.publish(10**6, (0.0, 0.0, 1.0))
        assert heard == []
        assert runtime.spin_until(executor, lambda: heard == [10**6], 30.0)


def test_the_choice_is_on_or_off(monkeypatch):
    monkeypatch.setenv(handoff.HANDOFF_ENV, "of")
    with pytest.raises(ValueError, match=handoff.HANDOFF_ENV):
        handoff.enabled()
    monkeypatch.delenv(handoff.HANDOFF_ENV)
    assert handoff.enabled()


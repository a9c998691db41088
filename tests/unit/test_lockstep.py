"""The lockstep protocol on its own, without ROS, in simulated time (rig_common.lockstep)."""
from rig_common.lockstep import PACE_LAG_NS, Due, Pace, Ready, Receiver, Repeat, Sender

MS = 1_000_000


def test_a_stamp_is_answered_once_both_inputs_have_arrived_in_either_order():
    r = Receiver[str](("sample", "reference"))
    assert r.receive(0, 0.1, "sample") is None
    assert r.receive(0, 1.0, "reference") == Ready((0.1, 1.0))
    r.answered(0, "u0")
    assert r.receive(1, 1.0, "reference") is None  # the reference may come first
    assert r.receive(1, 0.2, "sample") == Ready((0.2, 1.0))


def test_a_resent_sample_gets_the_stored_answer_and_a_repeated_reference_nothing():
    r = Receiver[str](("sample", "reference"))
    r.receive(5, 0.1, "sample")
    r.receive(5, 1.0, "reference")
    r.answered(5, "u5")
    assert r.receive(5, 0.1, "sample") == Repeat("u5")
    assert r.receive(5, 1.0, "reference") is None
    assert r.receive(4, 0.1, "sample") is None  # older than the answered one: nothing to do


def test_one_input_receiver_steps_each_new_stamp_and_repeats_the_last():
    r = Receiver[float]()
    assert r.receive(10, 0.6) == Ready((0.6,))
    r.answered(10, 0.5)
    assert r.receive(10, 0.6) == Repeat(0.5)
    assert r.receive(11, 0.7) == Ready((0.7,))


def test_unpaired_stamps_do_not_pile_up_without_bound():
    from rig_common import lockstep

    r = Receiver[str](("sample", "reference"))
    last = lockstep.PENDING_LIMIT + 50
    for ns in range(last + 1):  # a stray publisher of references, far ahead of the samples
        r.receive(ns, 1.0, "reference")
    assert r.held == last + 1
    assert r.receive(last - 1, 0.0, "sample") == Ready((0.0, 1.0))  # pairs, and drops the older ones
    assert r.held == 1  # only the reference of the last stamp waits
    r.answered(last - 1, "u")
    assert r.receive(0, 0.0, "sample") is None and r.held == 1  # older than the answer: not stored


def test_an_unanswered_sample_is_resent_every_period_until_answered():
    s = Sender(resend_after_ns=200 * MS, timeout_ns=5000 * MS)
    s.sent(0, now=0)
    assert s.due(199 * MS) is Due.NOTHING
    assert s.due(201 * MS) is Due.RESEND
    assert s.due(300 * MS) is Due.NOTHING  # the resend counts as sent again
    assert s.due(402 * MS) is Due.RESEND and s.resends == 2
    assert not s.answer(1)  # a stray stamp
    assert s.answer(0) and s.answers == 1
    assert not s.answer(0)  # a repeated answer
    assert s.due(10_000 * MS) is Due.NOTHING  # nothing outstanding


def test_the_timeout_counts_only_once_the_run_has_had_an_answer():
    s = Sender(resend_after_ns=200 * MS, timeout_ns=5000 * MS)
    s.sent(0, now=0)
    assert s.due(60_000 * MS) is Due.RESEND  # the graph may still be starting: resend, never give up
    s.answer(0)
    s.sent(1_000_000, now=60_000 * MS)
    assert s.due(64_000 * MS) is Due.RESEND
    assert s.due(65_001 * MS) is Due.TIMEOUT  # from when sample 1 first went out, resends or not


def test_a_paced_step_is_due_at_its_share_of_real_time_and_a_late_run_starts_a_new_schedule():
    pace = Pace(period_ns=1 * MS, factor=0.5)  # a 1-ms step every 2 ms of wall time
    assert pace.due(10, now=100 * MS)  # the first step asked about starts the schedule
    assert not pace.due(11, now=101 * MS)
    assert pace.due(11, now=102 * MS)
    assert pace.due(12, now=104 * MS + PACE_LAG_NS)  # late, within the lag: it catches up
    assert pace.due(13, now=104 * MS + PACE_LAG_NS)
    assert pace.due(14, now=200 * MS)  # too late: a new schedule from here, no burst
    assert not pace.due(15, now=201 * MS) and pace.due(15, now=202 * MS)


def test_a_change_of_pace_starts_a_new_schedule_and_no_pace_holds_nothing():
    pace = Pace(period_ns=1 * MS, factor=1.0)
    assert pace.due(0, now=0)
    assert not pace.due(5, now=1 * MS)
    pace.set_factor(0.0)
    assert pace.due(5, now=1 * MS) and pace.due(10_000, now=1 * MS)
    pace.set_factor(0.1)
    assert pace.due(6, now=2 * MS) and not pace.due(7, now=11 * MS) and pace.due(7, now=12 * MS)

"""The world's rules, without ROS or a clock: force inbox, lockstep barrier, relay network,
latency meter (the process tests then only check the wiring)."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.graph import Tree
from swarm_teleop_core.world.barrier import Action, StepBarrier
from swarm_teleop_core.world.inbox import clip_force, ForceInbox
from swarm_teleop_core.world.latency import LatencyMeter
from swarm_teleop_core.world.relays import parse_link_faults, RelayNetwork

H = 20_000_000  # 20 ms in ns
PATH = Tree(3, [(0, 1), (1, 2)])


def _inbox() -> ForceInbox:
    # two slaves bounded at 10 N, the operator (sender 2) at f_bar = 5 N
    names = ['/slave_1/cmd_force', '/slave_2/cmd_force', '/operator/force']
    return ForceInbox(np.array([10.0, 10.0, 5.0]), 2, names)


# --- inbox -----------------------------------------------------------------------------------
def test_clip_force_keeps_the_direction_and_saturates_the_magnitude():
    np.testing.assert_allclose(clip_force(np.array([3.0, 4.0]), 2.5), [1.5, 2.0])
    np.testing.assert_array_equal(clip_force(np.array([0.3, 0.4]), 2.5), [0.3, 0.4])


def test_inbox_keeps_the_newest_valid_force_per_sender():
    inbox = _inbox()
    assert inbox.offer(0, 0, [1.0, 2.0], now=0).kept
    assert inbox.offer(0, H, [3.0, 0.0], now=H).kept
    late = inbox.offer(0, 0, [9.0, 9.0], now=H)  # older than what is held
    assert late.valid and not late.kept
    np.testing.assert_array_equal(inbox.forces[0], [3.0, 0.0])
    assert list(inbox.stamps) == [H, -1, -1]


@pytest.mark.parametrize('force, stamp, kind', [([np.nan, 0.0], 0, 'non_finite'),
                                                ([1.0, 0.0], 2 * H, 'future')])
def test_inbox_rejects_non_finite_and_future_forces(force, stamp, kind):
    inbox = _inbox()
    received = inbox.offer(1, stamp, force, now=H)
    assert not received.valid and not received.kept
    assert [k for k, _ in received.warnings] == [kind]
    assert inbox.stamps[1] == -1


def test_inbox_clips_at_each_senders_bound():
    inbox = _inbox()
    received = inbox.offer(2, 0, [30.0, 40.0], now=0)  # the operator: bounded by f_bar = 5
    assert received.kept and received.warnings[0][0] == 'clipped'
    assert 'clipped to 5' in received.warnings[0][1]
    np.testing.assert_allclose(inbox.forces[2], [3.0, 4.0])
    inbox.offer(0, 0, [30.0, 40.0], now=0)  # a slave: bounded by 10
    np.testing.assert_allclose(np.linalg.norm(inbox.forces[0]), 10.0)


def test_two_different_forces_for_one_step_resolve_to_the_weaker():
    inbox = _inbox()
    inbox.offer(0, H, [4.0, 0.0], now=H)
    second = inbox.offer(0, H, [1.0, 0.0], now=H)
    assert second.kept and [k for k, _ in second.warnings] == ['conflict']
    np.testing.assert_array_equal(inbox.forces[0], [1.0, 0.0])
    inbox.offer(0, H, [7.0, 0.0], now=H)  # stronger again: the weaker one stays
    np.testing.assert_array_equal(inbox.forces[0], [1.0, 0.0])
    assert not inbox.offer(0, H, [1.0, 0.0], now=H).warnings  # the same again is no conflict


# --- barrier ---------------------------------------------------------------------------------
def test_a_step_waits_for_every_slave_and_the_operator():
    barrier = StepBarrier(2, absent_after=3)
    stamps = np.array([H, -1, H])
    assert barrier.waiting_for(H, stamps) == [1]
    stamps[1] = H
    assert barrier.waiting_for(H, stamps) == []
    assert StepBarrier(2, expect_operator=False).waiting_for(H, np.array([H, H, -1])) == []
    assert barrier.waiting_for(H, np.array([H, H, 0])) == [2]  # the operator's index is N


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.sampled_from([-1, 0, H]), min_size=n + 1, max_size=n + 1),
    st.lists(st.booleans(), min_size=n + 1, max_size=n + 1), st.booleans())))
def test_the_vectorised_barrier_is_the_definition(case):
    """waiting_for: the senders whose stamp is not t and that are not absent (the operator,
    index N, only when expected), in order; complete: that list is empty."""
    n, stamps, absent, expect_operator = case
    barrier = StepBarrier(n, expect_operator=expect_operator)
    barrier.absent[:] = absent
    expected = [i for i in range(n + 1) if stamps[i] != H and not absent[i]
                and (i < n or expect_operator)]
    assert barrier.waiting_for(H, np.array(stamps)) == expected
    assert all(type(i) is int for i in barrier.waiting_for(H, np.array(stamps)))
    assert barrier.complete(H, np.array(stamps)) == (expected == [])


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.sampled_from([-1, 0, H, 2 * H]), min_size=n + 1, max_size=n + 1),
    st.lists(st.booleans(), min_size=n + 1, max_size=n + 1))))
def test_slaves_answered_means_every_present_slave_has_a_force_for_the_step_or_later(case):
    """Realtime (the world's deferred monitoring): the operator does not count, a newer
    force does, an absent slave is not waited for."""
    n, stamps, absent = case
    barrier = StepBarrier(n)
    barrier.absent[:] = absent
    expected = all(stamps[i] >= H or absent[i] for i in range(n))
    assert barrier.slaves_answered(H, np.array(stamps)) == expected


def test_slaves_answered_by_hand():
    barrier = StepBarrier(2)
    assert not barrier.slaves_answered(H, np.array([H, 0, H]))
    assert barrier.slaves_answered(H, np.array([H, 2 * H, -1]))  # no operator force: still in
    barrier.absent[1] = True
    assert barrier.slaves_answered(H, np.array([H, -1, -1]))


def test_a_sender_missing_absent_after_steps_is_no_longer_waited_for_until_it_is_back():
    barrier = StepBarrier(2, absent_after=3)
    stamps = np.array([0, -1, 0])
    for step in range(1, 3):
        assert barrier.timed_out(barrier.waiting_for(0, stamps)) == []
        assert barrier.consecutive_missed[1] == step
    assert barrier.timed_out([1]) == [1]  # the third consecutive miss
    barrier.absent[1] = True
    assert barrier.waiting_for(0, stamps) == []
    assert barrier.missed_steps == 3 and list(barrier.missed_by_slave) == [0, 3]
    assert barrier.arrived(1) is True  # back: waited for again, count reset
    assert barrier.consecutive_missed[1] == 0 and barrier.waiting_for(0, stamps) == [1]
    assert barrier.arrived(1) is False


def test_only_a_slave_that_published_and_fell_silent_is_gone():
    barrier = StepBarrier(3)
    barrier.absent[:] = True
    # slave 1 never published (relayed, so a world can be tested alone), 2 and 3 did
    np.testing.assert_array_equal(barrier.gone(np.array([-1, 0, H, H])), [False, True, True])


def test_realtime_silence_is_counted_on_the_wall_clock_from_the_last_input_heard():
    barrier = StepBarrier(3)
    second = 1_000_000_000
    barrier.heard(0, 10 * second)
    barrier.heard(1, 40 * second)  # slave 3 never published: not silent, just not there yet
    barrier.heard(3, 10 * second)  # the operator is not a slave: never silent here
    assert barrier.silent(50 * second, silent_after_ns=20 * second) == [0]
    assert barrier.silent(50 * second, silent_after_ns=5 * second) == [0, 1]
    barrier.absent[0] = True
    assert barrier.silent(50 * second, silent_after_ns=20 * second) == []


def test_only_slaves_heard_from_since_the_last_tick_are_answering():
    barrier = StepBarrier(4)
    for sender, at in ((0, 100), (1, 80), (2, 10)):  # slave 4 never published
        barrier.heard(sender, at)
    np.testing.assert_array_equal(barrier.answering(80), [True, True, False, False])
    barrier.absent[1] = True
    np.testing.assert_array_equal(barrier.answering(0), [True, False, True, False])


@pytest.mark.parametrize('waited, since_publish, expected', [
    (2.5, 0.0, Action.ADVANCE), (0.5, 0.3, Action.RESEND), (0.5, 0.1, Action.WAIT),
    (0.05, 0.06, Action.RESEND)])  # timeout 0.1 s: re-send after min(0.2, 0.05) s
def test_watchdog_decides_from_wall_intervals(waited, since_publish, expected):
    timeout = 2.0 if expected is not Action.RESEND or waited > 0.1 else 0.1
    assert StepBarrier.action(waited, timeout, since_publish, 0.2) is expected


# --- relays ----------------------------------------------------------------------------------
def test_link_fault_spec_overrides_the_defaults_per_link():
    faults = parse_link_faults(PATH, 0.1, 0, '2-3:0.5:2')
    assert faults == {(0, 1): (0.1, 0), (1, 0): (0.1, 0), (1, 2): (0.5, 2), (2, 1): (0.5, 2)}
    with pytest.raises(SwarmTeleopError, match='1-3 is not a tree link'):
        parse_link_faults(PATH, 0.0, 0, '1-3:0:0')
    with pytest.raises(SwarmTeleopError, match='is not "i-j:drop:delay"'):
        parse_link_faults(PATH, 0.0, 0, '1-2:x')
    with pytest.raises(SwarmTeleopError, match='drop must be in'):
        parse_link_faults(PATH, 1.5, 0, '')


def _positions(k: float) -> np.ndarray:
    return np.array([[0.0, 0.0], [0.5, 0.0], [1.0 + k, 0.0]])


def test_relays_are_range_gated_and_skip_gone_senders():
    net = RelayNetwork(PATH, parse_link_faults(PATH, 0.0, 0, ''))
    gone = np.zeros(3, dtype=bool)
    out = net.step(0, _positions(0), np.array([0.5, 0.5]), 1.0, gone, announce_drops=True)
    assert {(d.receiver, d.sender) for d in out} == {(0, 1), (1, 0), (1, 2), (2, 1)}
    out = net.step(1, _positions(1), np.array([0.5, 1.5]), 1.0, gone, announce_drops=True)
    assert {(d.receiver, d.sender) for d in out} == {(0, 1), (1, 0)}  # link 2-3 beyond r
    gone[1] = True
    out = net.step(2, _positions(0), np.array([0.5, 0.5]), 1.0, gone, announce_drops=True)
    assert {(d.receiver, d.sender) for d in out} == {(1, 0), (1, 2)}  # slave 2 sends nothing


def test_delayed_relays_leave_late_with_their_own_stamp_and_only_in_range():
    net = RelayNetwork(PATH, parse_link_faults(PATH, 0.0, 2, ''))
    gone = np.zeros(3, dtype=bool)
    lengths = np.array([0.5, 0.5])
    assert net.step(0, _positions(0), lengths, 1.0, gone, True) == []
    assert net.step(1, _positions(0.1), lengths, 1.0, gone, True) == []
    out = net.step(2, _positions(0.2), lengths, 1.0, gone, True)
    assert {d.step for d in out} == {0}
    relay = next(d for d in out if (d.receiver, d.sender) == (1, 2))
    np.testing.assert_array_equal(relay.position, [1.0, 0.0])  # the pose of step 0
    out = net.step(3, _positions(0.3), np.array([0.5, 2.0]), 1.0, gone, True)
    assert {(d.receiver, d.sender) for d in out} == {(0, 1), (1, 0)}  # 2-3 out of range now


def test_drops_are_seeded_counted_and_announced_only_in_lockstep():
    def run(seed, announce):
        net = RelayNetwork(PATH, parse_link_faults(PATH, 0.5, 0, ''), seed)
        log = [net.step(k, _positions(0), np.array([0.5, 0.5]), 1.0, np.zeros(3, dtype=bool),
                        announce) for k in range(200)]
        return net, log
    net, log = run(3, True)
    again, log_again = run(3, True)
    notices = sum(d.position is None for step in log for d in step)
    delivered = sum(d.position is not None for step in log for d in step)
    assert net.dropped == again.dropped == notices and 300 < notices < 500  # ~ 50 % of 800
    assert notices + delivered == 800
    assert [[(d.receiver, d.sender, d.position is None) for d in s] for s in log] == \
        [[(d.receiver, d.sender, d.position is None) for d in s] for s in log_again]
    quiet, quiet_log = run(3, False)
    assert quiet.dropped == net.dropped and all(d.position is not None
                                                for s in quiet_log for d in s)


# --- latency ---------------------------------------------------------------------------------
def test_latency_counts_the_first_answer_of_each_sender_per_step():
    meter = LatencyMeter(H)
    meter.published(0, 0, now_ns=1_000_000)
    meter.published(0, 0, now_ns=9_000_000)  # a re-send keeps the first time
    meter.answered_by(0, 0, now_ns=3_000_000)
    meter.answered_by(0, 0, now_ns=8_000_000)  # the same sender again: not counted
    meter.answered_by(1, 0, now_ns=5_000_000)
    meter.answered_by(1, H, now_ns=5_000_000)  # a step never published: not counted
    assert list(meter.latencies) == [2.0, 4.0]
    assert meter.percentiles()[0] == pytest.approx(3.0)
    assert all(np.isnan(LatencyMeter(H).percentiles()))


def test_publishing_time_counts_each_step_once_from_its_first_publication():
    meter = LatencyMeter(H)
    meter.sent(0, now_ns=2_000_000)  # never published: not counted
    meter.published(0, 0, now_ns=1_000_000)
    meter.sent(0, now_ns=1_500_000)
    meter.published(0, 0, now_ns=9_000_000)  # a re-send: neither counted again
    meter.sent(0, now_ns=9_200_000)
    meter.published(H, 1, now_ns=21_000_000)
    meter.sent(H, now_ns=23_000_000)
    assert list(meter.publishing) == [0.5, 2.0]
    assert meter.publishing_percentiles()[0] == pytest.approx(1.25)
    assert all(np.isnan(LatencyMeter(H).publishing_percentiles()))

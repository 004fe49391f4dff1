"""A robot bridge's fast stop: a body lost on the motion-capture frames themselves
(swarm_teleop_core.safety.FrameWatch), against hand-derived cases and a property."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.safety import FrameWatch, SafetyLimits, SafetyMonitor, Trip

FRAME = 0.01  # 100 Hz


def deliver(watch: FrameWatch, frame: int, bodies=(1, 2, 3, 4)) -> list[int]:
    """Frame number ``frame`` of ``bodies``, stamped alike; the bodies lost by it."""
    lost = []
    for body in bodies:
        lost += watch.frame(body, frame * FRAME)
    return lost


def test_a_body_is_lost_on_the_first_frame_after_it_missed_three():
    watch = FrameWatch({1: 3, 2: 3, 3: 3, 4: 3})
    assert deliver(watch, 0) == []
    assert deliver(watch, 1, (1, 3, 4)) == []  # body 2's frame 1 may still come
    assert deliver(watch, 2, (1, 3, 4)) == []  # now it missed frame 1
    assert deliver(watch, 3, (1, 3, 4)) == []  # ... and 2
    assert watch.missed(2) == 2
    # frame 4: it missed 1, 2 and 3; body 1's frame 4 tells, at once
    assert watch.frame(1, 4 * FRAME) == [2]
    assert watch.missed(2) == 3
    assert watch.frame(3, 4 * FRAME) == []  # reported once
    assert deliver(watch, 5, (1, 3, 4)) == []
    assert deliver(watch, 6) == []  # body 2 is back
    assert not watch.lost.any() and watch.missed(2) == 0


def test_a_frame_of_the_lost_body_late_on_its_topic_is_no_loss():
    """Each body's frames come on their own topic: body 2's frame of an instant may come
    after body 1's next one."""
    watch = FrameWatch({1: 3, 2: 3})
    lost = []
    for frame in range(100):
        lost += watch.frame(1, frame * FRAME)
        if frame > 1:
            lost += watch.frame(2, (frame - 1) * FRAME)  # one frame behind on its topic
    assert lost == []


def test_two_missed_frames_are_no_loss():
    watch = FrameWatch({1: 3, 2: 3})
    lost = []
    for frame in range(200):  # body 2 misses two of every three frames
        lost += watch.frame(1, frame * FRAME)
        if frame % 3 == 0:
            lost += watch.frame(2, frame * FRAME)
    assert lost == []


@pytest.mark.parametrize('order', ['one per subscription per wake', 'arrival'])
def test_a_stall_of_the_reader_delays_every_body_alike_and_loses_none(order):
    """After a 0.3 s stall each body's subscription holds its newest 5 frames (SENSOR_QOS
    depth). rclpy's SingleThreadedExecutor takes one per subscription per wake; the events
    executor (the project's default) takes them in arrival order, which is the driver's
    publication order, frame by frame (its bodies in turn)."""
    watch = FrameWatch({1: 3, 2: 3, 3: 3})
    deliver(watch, 0, (1, 2, 3))
    lost = []
    bodies = (3, 1, 2) if order == 'one per subscription per wake' else (1, 2, 3)
    for frame in range(26, 31):
        for body in bodies:
            lost += watch.frame(body, frame * FRAME)
    assert lost == []


def test_frames_stamped_alike_count_one_by_one_and_are_no_newer():
    """A driver that fell behind sends several frames with one stamp."""
    watch = FrameWatch({1: 3, 2: 3})
    watch.frame(1, 0.0)
    watch.frame(2, 0.0)
    # four frames, one stamp: the fourth is the third body 2 missed
    assert [watch.frame(1, 0.05) for _ in range(4)] == [[], [], [], [2]]
    watch = FrameWatch({1: 3, 2: 3})
    watch.frame(1, 0.0)
    watch.frame(2, 0.0)
    assert [watch.frame(1, 0.0) for _ in range(5)] == [[]] * 5  # not after body 2's last


def test_one_body_or_zero_frames_is_never_lost():
    watch = FrameWatch({1: 3})
    assert all(watch.frame(1, k * FRAME) == [] for k in range(0, 100, 7))
    watch = FrameWatch({1: 3, 2: 0})
    watch.frame(2, 0.0)
    assert all(watch.frame(1, k * FRAME) == [] for k in range(1, 100))


def test_a_body_never_seen_is_not_lost_by_the_frames():
    """Its first frame is the watchdog's start-up business (``pose_startup``)."""
    watch = FrameWatch({1: 3, 2: 3})
    assert all(watch.frame(1, k * FRAME) == [] for k in range(50))


@pytest.mark.parametrize('frames', [-1, 15, 2.5, True])
def test_bad_frame_counts_are_refused(frames):
    with pytest.raises(SwarmTeleopError, match='stale_frames: must be an integer'):
        FrameWatch({1: frames})


def test_a_body_added_twice_is_refused():
    watch = FrameWatch({1: 3})
    with pytest.raises(SwarmTeleopError, match='body 1 is watched already'):
        watch.add(1, 3)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.lists(st.lists(st.booleans(), min_size=4, max_size=4),
                                   min_size=1, max_size=60))
def test_lost_exactly_when_another_body_got_k_frames_after_its_last(k, seen):
    """Property: with frames delivered in stamp order, body b is reported lost on the frame
    at which some other body's count of frames stamped after b's last one reaches k + 1 (b
    had one before; the newest may be in flight for b), and again only after it was back."""
    watch = FrameWatch({b: k for b in range(4)})
    last = [None] * 4
    after = [[0] * 4 for _ in range(4)]  # after[b][j]: j's frames since b's last
    lost = [False] * 4
    for frame, row in enumerate(seen):
        for j in range(4):
            if not row[j]:
                continue
            got = watch.frame(j, frame * FRAME)
            last[j], lost[j], after[j] = frame, False, [0] * 4
            expected = []
            for b in range(4):
                if b != j and last[b] is not None and last[b] < frame:
                    after[b][j] += 1
                    if not lost[b] and after[b][j] >= k + 1:
                        lost[b] = True
                        expected.append(b)
            assert got == expected, (frame, j)


def test_the_watchdog_latches_a_reported_loss_with_its_rule_and_robots():
    m = SafetyMonitor(3, ((0, 1), (0, 2)), radius=1.0)
    trip = Trip('pose_stale', (2,), 'robot_2 missed 3 motion-capture frames', 1.5)
    assert m.report(trip) == trip and m.stopped and m.trip.rule == 'pose_stale'
    assert m.report(Trip('pose_stale', (3,), 'another', 1.6)) is None  # latched: the first
    assert m.history == [trip]
    assert np.isclose(m.scale(), 0.0)


def test_a_resume_after_a_reported_loss_waits_for_a_newer_state_of_the_robot():
    """The bridge saw the loss before the watchdog's age rule could: a resume at once is
    refused naming the robot, though its last state is younger than ``pose_timeout``;
    a state of it stamped after its last one before the loss clears that."""
    m = SafetyMonitor(3, ((0, 1), (0, 2)), radius=1.0,
                      limits=SafetyLimits(pose_timeout=0.5, command_timeout=5.0))
    for t in (0.0, 0.02, 0.04):
        for i in range(3):
            m.pose(i, t, np.zeros(4))
            m.command(i, t)
        m.links(np.array([0.5, 0.5]), t)
    m.report(Trip('pose_stale', (2,), 'bridge_2: robot lost', 0.05), {2: 0.04})
    done, why = m.resume(0.06)
    assert not done and 'no fresh pose of slaves 2 ' in why, why
    m.pose(1, 0.04, np.zeros(4))  # the last one again (in flight): not newer
    assert not m.resume(0.06)[0]
    m.pose(1, 0.08, np.zeros(4))
    assert m.resume(0.08) == (True, 'resumed (was: bridge_2: robot lost)')


def test_a_loss_reported_while_stopped_still_holds_the_resume():
    m = SafetyMonitor(2, ((0, 1),), radius=1.0, limits=SafetyLimits(pose_timeout=0.5))
    for i in range(2):
        m.pose(i, 0.0, np.zeros(4))
        m.command(i, 0.0)
    m.links(np.array([0.5]), 0.0)
    m.stop(0.01)
    assert m.report(Trip('pose_stale', (1,), 'bridge_1: lost', 0.02), {1: 0.0}) is None
    done, why = m.resume(0.03)
    assert not done and 'slaves 1 ' in why, why


def test_a_resume_within_the_start_up_allowance_judges_the_real_age():
    """No pose is stale by its age for the rules within ``pose_startup``, but a resume
    then still needs every pose fresh: slave 3, silent since 0.03 s, holds it at 0.3 s."""
    m = SafetyMonitor(3, ((0, 1), (0, 2)), radius=1.0,
                      limits=SafetyLimits(pose_timeout=0.05, pose_startup=1.0))
    for k in range(31):
        t = 0.01 * k
        for i in range(3):
            if i != 2 or k <= 3:
                m.pose(i, t, np.zeros(4))
            m.command(i, t)
        m.links(np.array([0.5, 0.5]), t)
        assert m.check(t) is None  # the start-up allowance
    m.stop(0.3)
    done, why = m.resume(0.3)
    assert not done and 'no fresh pose of slaves 3 ' in why, why

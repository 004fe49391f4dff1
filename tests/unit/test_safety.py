"""The safety layer's rules (swarm_teleop_core.safety), against hand-derived cases."""

from __future__ import annotations

from dataclasses import replace

from hypothesis import given, strategies as st
import numpy as np
import pytest
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.safety import frames_missed, operator_scale, SafetyLimits, \
    SafetyMonitor

EDGES = ((0, 1), (0, 2))  # slaves 1-2 and 1-3
LIMITS = SafetyLimits(pose_timeout=0.05, pose_startup=0.01, margin_warn=0.2, margin_stop=0.05,
                      command_timeout=0.25, plant_timeout=0.5, tracking_error=0.1)
STALL_LIMITS = replace(LIMITS, command_timeout=1.0)  # commands stall too (emulated: 1 s)


def healthy(t: float = 0.0, limits: SafetyLimits = LIMITS) -> SafetyMonitor:
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=limits)
    feed(m, t)
    return m


def feed(m: SafetyMonitor, t: float, margins=(0.5, 0.5), skip=()) -> None:
    for i in range(3):
        if i not in skip:
            m.pose(i, t, np.array([i, 0.0]))
            m.command(i, t)
    m.links(np.array(margins), t)
    m.plant_alive(t)


def test_a_healthy_swarm_runs_at_full_operator_force():
    m = healthy()
    feed(m, 0.04)
    assert m.check(0.04, wall=0.04) is None and not m.stopped and m.scale() == 1.0


def test_the_operator_scale_falls_linearly_from_the_warning_to_the_stop_margin():
    # warn at 0.2 r, stop at 0.05 r, r = 2: margins 0.4 -> 1, 0.1 -> 0, 0.25 -> 0.5
    for margin, expected in ((0.5, 1.0), (0.4, 1.0), (0.25, 0.5), (0.1, 0.0), (-0.1, 0.0)):
        assert operator_scale(np.array([1.0, margin]), 2.0, LIMITS) == pytest.approx(expected)
    assert operator_scale(np.array([np.nan]), 2.0, LIMITS) == 0.0
    assert operator_scale(np.array([]), 2.0, LIMITS) == 1.0
    assert operator_scale(np.array([np.inf]), 2.0, LIMITS) == 1.0  # no link table yet


@given(st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=8))
def test_the_scale_is_in_0_1_and_never_grows_as_the_smallest_margin_shrinks(margins):
    a = operator_scale(np.array(margins), 1.0, LIMITS)
    b = operator_scale(np.array(margins) - 0.01, 1.0, LIMITS)
    assert 0.0 <= b <= a <= 1.0


def test_a_stale_pose_stops_the_swarm_naming_the_slave():
    # slave 2's last pose is from t = 0.02: overdue at 0.07 (pose_timeout 0.05), stale once
    # another slave sent 3 states after that (0.08, 0.10, 0.12)
    m = healthy()
    feed(m, 0.02)
    for t in (0.04, 0.06, 0.08, 0.10):
        feed(m, t, skip=(1,))
    assert m.check(0.10) is None  # overdue, but 2 frames since: not yet
    feed(m, 0.12, skip=(1,))
    trip = m.check(0.12)
    assert trip.rule == 'pose_stale' and trip.slaves == (2,) and m.stopped and m.scale() == 0
    assert 'slaves 2' in trip.reason and '0.05 s' in trip.reason


def test_a_stall_that_delays_every_state_alike_is_no_stale_pose():
    """After a 0.2 s stall of the whole machine the first state to arrive moves the newest
    stamp by 0.2 s, but by one frame only: the others are not stale before theirs come."""
    m = healthy(limits=STALL_LIMITS)
    for t in (0.02, 0.04, 0.06):
        feed(m, t)
    m.pose(0, 0.26, np.zeros(2))
    assert m.check(0.26) is None
    m.pose(1, 0.26, np.zeros(2))
    m.pose(2, 0.26, np.zeros(2))
    assert m.check(0.26) is None and not m.stopped
    for t in (0.28, 0.30, 0.32, 0.34):  # slave 3 overdue at 0.31
        feed(m, t, skip=(2,))
    assert m.check(0.34) is None  # 2 frames of the others since: not yet
    feed(m, 0.36, skip=(1, 2))
    trip = m.check(0.36)
    assert trip.rule == 'pose_stale' and trip.slaves == (3,)


def test_states_sent_before_a_stall_are_no_evidence_against_a_slave_behind():
    """Seen on emulated robots with a loaded machine: slave 3's last two states before a
    0.35 s stall of every process never came; after it slave 1 delivers a late state and one
    fresh one before slave 3's fresh one. Slave 1 is 3 states ahead of slave 3's last, but
    only 1 ahead of the time slave 3 became overdue: no trip."""
    m = healthy(limits=STALL_LIMITS)
    for t in (0.02, 0.04):
        feed(m, t)
    for t in (0.06, 0.08):
        feed(m, t, skip=(2,))
    feed(m, 0.42, skip=(1, 2))  # after the stall
    assert m.check(0.42) is None
    feed(m, 0.44)
    assert m.check(0.44) is None and not m.stopped


def test_frames_missed_counts_the_most_newer_states_of_any_other_slave():
    recent = np.array([[0.0, 0.02, 0.04, 0.06],
                       [0.0, 0.02, np.nan, np.nan],
                       [0.01, 0.05, 0.09, np.nan]])
    missed = frames_missed(np.array([0.06, 0.02, np.nan]), recent)
    # since 0.06 for slave 1: 0.09 of slave 3; since 0.02 for slave 2: 2 of slave 1 (0.04,
    # 0.06) and of slave 3; never seen: 0
    assert list(missed) == [1, 2, 0]


def test_states_thinned_alike_by_a_starved_machine_are_no_stale_pose():
    """Every bridge publishes only every few periods, each on its own grid steps (seen with
    both cores busy): the distinct stamps pile up, but no other stream moves on by 3 of its
    own before slave 2's next state comes."""
    m = healthy()
    for i, t in ((1, 0.18), (0, 0.18), (2, 0.20), (0, 0.22), (2, 0.26)):
        m.pose(i, t, np.zeros(2))
        m.command(i, t)
    m.pose(0, 0.30, np.zeros(2))  # 0.12 s after slave 2's last, 2 of slave 1's own
    assert m.check(0.30) is None
    m.pose(1, 0.30, np.zeros(2))
    assert m.check(0.30) is None and not m.stopped


def test_a_non_finite_pose_stops_at_once():
    m = healthy()
    m.pose(1, 0.01, np.array([np.nan, 0.0]))
    trip = m.check(0.01)
    assert trip.rule == 'pose_non_finite' and trip.slaves == (2,)


@pytest.mark.parametrize('margins, rule, slaves', [
    ((0.04, 0.5), 'margin', (1, 2)),  # below 0.05 r
    ((0.5, 0.0), 'link_at_r', (1, 3)),
    ((0.5, -0.2), 'link_at_r', (1, 3)),
    ((np.nan, 0.5), 'link_at_r', (1, 2)),
])
def test_a_link_near_or_at_r_stops_the_swarm(margins, rule, slaves):
    m = healthy()
    m.links(np.array(margins), 0.0)
    trip = m.check(0.0)
    assert (trip.rule, trip.slaves) == (rule, slaves)


def test_a_silent_slave_and_an_ended_process_stop_the_swarm():
    m = healthy()
    feed(m, 0.3, skip=(2,))
    m.pose(2, 0.3, np.zeros(2))  # its pose still comes (the world), its commands do not
    trip = m.check(0.3)
    assert trip.rule == 'command_silent' and trip.slaves == (3,)
    other = healthy()
    other.process_ended(1)
    assert other.check(0.0).rule == 'process_ended'
    other.command(1, 0.01)  # it is back
    assert other.resume(0.01)[0]


def test_a_tolerated_death_is_no_reason_to_stop_but_other_silences_are():
    m = SafetyMonitor(3, EDGES, 1.0, SafetyLimits(stop_on_slave_death=False))
    feed(m, 0.0)
    m.process_ended(1)
    feed(m, 0.3, skip=(1,))
    for i in (1,):
        m.pose(i, 0.3, np.zeros(2))
    assert m.check(0.3) is None
    feed(m, 0.6, skip=(1, 2))
    m.pose(1, 0.6, np.zeros(2))
    m.pose(2, 0.6, np.zeros(2))
    trip = m.check(0.6)
    assert trip.rule == 'command_silent' and trip.slaves == (3,)


def test_a_silent_plant_is_counted_on_the_wall_clock():
    m = healthy()
    assert m.check(0.0, wall=0.4) is None
    assert m.check(0.0, wall=0.55) is None  # silent 0.55 s, heard up to 0.4 s
    assert m.check(0.0, wall=0.6).rule == 'plant_silent'  # heard 0.55 s of silence


def test_the_checkers_own_stall_is_not_the_plants_silence():
    """The previous check heard the plant 0.1 s ago; the checker then stalls 1 s: its timer
    runs before the queued states, and only a plant still silent after them trips."""
    m = healthy()
    assert m.check(0.0, wall=0.1) is None
    assert m.check(0.0, wall=1.1) is None  # 1.1 s since the plant, 0.1 s of them heard
    m.plant_alive(1.101)  # a queued state, taken after the timer
    assert m.check(0.0, wall=1.11) is None
    silent = healthy()
    assert silent.check(0.0, wall=0.1) is None
    assert silent.check(0.0, wall=1.1) is None
    assert silent.check(0.0, wall=1.11).rule == 'plant_silent'  # nothing was queued


def test_tracking_error_above_its_allowance_stops_the_swarm():
    m = healthy()
    m.tracking_error(0, 0.09)
    assert m.check(0.0) is None
    m.tracking_error(0, 0.11)
    assert m.check(0.0).rule == 'tracking'


def test_resume_is_refused_while_a_rule_fails_and_accepted_after():
    m = healthy()
    assert m.stop(0.0).rule == 'manual' and m.stopped
    assert m.stop(0.0) is None  # already stopped: the first reason is kept
    feed(m, 0.2, skip=(1,))  # slave 2: no pose since t = 0
    done, why = m.resume(0.2)
    assert not done and 'no fresh pose of slaves 2' in why and m.stopped
    feed(m, 0.21)
    done, why = m.resume(0.21)
    assert done and 'stopped by request' in why and not m.stopped
    assert [t.rule for t in m.history] == ['manual']


def test_no_resume_before_any_pose_and_the_first_trip_is_kept():
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=LIMITS)
    m.stop(0.0)
    assert m.resume(0.0) == (False, 'refused: no pose has come yet')
    feed(m, 0.0)
    m.links(np.array([0.0, 0.5]), 0.0)
    assert m.check(0.0) is None  # already stopped: nothing new
    assert m.trip.rule == 'manual'


@pytest.mark.parametrize('field, value, message', [
    ('pose_timeout', 0.0, 'pose_timeout: must be positive'),
    ('pose_frames', 0, 'pose_frames: must be an integer >= 1'),
    ('margin_stop', 1.0, r'margin_stop: must be in \[0, 1\)'),
    ('margin_warn', 0.01, r'margin_warn: must be in \[margin_stop, 1\)'),
])
def test_bad_limits_are_refused_naming_the_field(field, value, message):
    with pytest.raises(SwarmTeleopError, match=message):
        SafetyMonitor(3, EDGES, 1.0, SafetyLimits(**{field: value}))


def test_a_dead_run_process_stops_the_swarm_even_when_slave_deaths_are_tolerated():
    m = SafetyMonitor(3, EDGES, radius=1.0,
                      limits=SafetyLimits(**{**LIMITS.__dict__, 'stop_on_slave_death': False}))
    feed(m, 0.0)
    m.process_died('swarm_network')
    trip = m.check(0.0)
    assert trip.rule == 'process_ended' and trip.slaves == ()
    assert trip.reason == 'process swarm_network ended'


def test_a_first_pose_may_come_later_than_the_others_within_the_start_up_allowance():
    limits = SafetyLimits(**{**LIMITS.__dict__, 'pose_startup': 0.5})
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=limits)
    for k in range(1, 31):  # slaves 1 and 2 for 0.3 s; slave 3's first pose not yet
        t = 0.01 * k
        for i in (0, 1):
            m.pose(i, t, np.zeros(2))
            m.command(i, t)
        assert m.check(t) is None
    assert m.stop(0.3) and not m.resume(0.3)[0]  # a resume needs every slave's pose
    assert 'slaves 3' in m.resume(0.3)[1]
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=limits)
    for k in range(1, 80):  # slave 3 never comes: stale from 0.01 + 0.5 + 0.05 s on
        t = 0.01 * k
        for i in (0, 1):
            m.pose(i, t, np.zeros(2))
            m.command(i, t)
        trip = m.check(t)
        if trip is not None:
            break
    assert trip.rule == 'pose_stale' and trip.slaves == (3,) and t > 0.55


def test_the_monitor_names_the_inputs_it_has_not_seen_until_every_one_came():
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=LIMITS)
    assert m.missing_inputs() == ['a pose of slave 1', 'a pose of slave 2',
                                  'a pose of slave 3', 'a link table']
    m.pose(0, 0.0, np.zeros(2))
    m.pose(2, 0.0, np.array([np.nan, 0.0]))  # not finite: not seen
    m.links(np.array([0.5, 0.5]), 0.0)
    assert m.missing_inputs() == ['a pose of slave 2', 'a pose of slave 3']
    m.pose(1, 0.02, np.zeros(2))
    m.pose(2, 0.02, np.zeros(2))
    assert m.missing_inputs() == []


def test_no_pose_is_stale_by_its_age_within_the_start_up_allowance():
    """Every stream is still being matched at start-up: a slave whose states pause in the
    first ``pose_startup`` seconds trips nothing; the same pause after it does."""
    limits = SafetyLimits(**{**LIMITS.__dict__, 'pose_startup': 0.5})
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=limits)
    trips = []
    for k in range(0, 120):
        t = 0.01 * k
        for i in range(3):
            if i != 2 or not (10 <= k < 40 or 70 <= k < 100):  # slave 3 pauses twice
                m.pose(i, t, np.zeros(2))
            m.command(i, t)
        m.links(np.array([0.5, 0.5]), t)
        trip = m.check(t)
        if trip is not None:
            trips.append((round(t, 2), trip.rule, trip.slaves))
            break
    assert len(trips) == 1 and trips[0][1:] == ('pose_stale', (3,)), trips
    assert 0.7 + 0.05 < trips[0][0] < 1.0, trips  # in the second pause, after 0.5 s


def test_a_resume_before_any_pose_names_every_reason_at_once():
    """A short margin trips at the first link table, maybe before any pose came: the refusal
    says both (the emulated margin case saw only "no pose has come yet" once)."""
    m = SafetyMonitor(3, EDGES, radius=1.0, limits=LIMITS)
    m.links(np.array([0.01, 0.5]), 0.0)
    assert m.check(0.0).rule == 'margin'
    done, why = m.resume(0.0)
    assert not done and why.startswith('refused: no pose has come yet; tree links 1-2'), why

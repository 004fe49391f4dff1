"""The realtime overload policy (slow / stop / warn) without ROS or a clock."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_teleop_core.world.pacer import OverloadPacer

H = 20_000_000


def test_lateness_counts_the_periods_the_oldest_live_answer_trails():
    stamps = np.array([10 * H, 9 * H, 7 * H, -1])
    live = np.array([True, True, True, True])
    assert OverloadPacer.lateness(stamps, live, 10 * H, H) == 3  # never answered: left out
    live[2] = False  # absent slaves are not waited for
    assert OverloadPacer.lateness(stamps, live, 10 * H, H) == 1
    assert OverloadPacer.lateness(stamps[:1], live[:1], 10 * H, H) == 0
    assert OverloadPacer.lateness(stamps, np.zeros(4, bool), 10 * H, H) == 0


def _feed(pacer: OverloadPacer, lateness: list[int], start: int = 0) -> list:
    changes = [pacer.observe(start + k, a) for k, a in enumerate(lateness)]
    return [c for c in changes if c is not None]


def test_slow_lowers_the_factor_when_answers_come_late_and_raises_it_back():
    pacer = OverloadPacer('slow', 1.0, covered_delay=1, window=10, late_fraction=0.1,
                          recover_after=30)
    assert _feed(pacer, [0] * 50) == []  # in time: nothing to do
    late = _feed(pacer, [1, 0] * 10, start=50)  # half the steps one period late
    assert late and all(c.action == 'slow' for c in late)
    assert pacer.factor == pytest.approx(0.7 ** len(late)) and pacer.factor < 1.0
    back = _feed(pacer, [0] * 400, start=70)
    # once a whole window has been in time, the factor only goes back up, to the nominal one
    recovering = [c for c in back if c.step >= 70 + 10]
    assert recovering and {c.action for c in recovering} == {'recover'}
    assert [c.factor for c in recovering] == sorted(c.factor for c in recovering)
    assert pacer.factor == 1.0
    assert pacer.changes == late + back  # every change is kept for the record


def test_the_latest_live_sender_is_named_in_the_reason():
    stamps = np.array([10 * H, 7 * H, 4 * H, -1])
    live = np.array([True, True, False, True])  # slave 3 is silent: not counted
    assert OverloadPacer.latest(stamps, live) == 1
    assert OverloadPacer.latest(stamps, np.zeros(4, bool)) is None
    change = OverloadPacer('slow', 1.0).observe(10, 3, 'slave_2')
    assert 'a force 3 periods late from slave_2' in change.reason


def test_an_answer_beyond_the_design_slows_at_once():
    pacer = OverloadPacer('slow', 1.0, covered_delay=1, window=25)
    change = pacer.observe(3, 2)
    assert change.action == 'slow' and '2 periods late' in change.reason
    assert pacer.observe(4, 2) is None  # the answers get a few steps to catch up
    assert pacer.worst_lateness == 2 and pacer.late_steps == 2


def test_by_default_the_factor_recovers_as_fast_as_it_fell():
    pacer = OverloadPacer('slow', 1.0, covered_delay=1, window=25)
    fell = _feed(pacer, [3, 0, 0, 0, 0] * 6)  # answers beyond the design, every 5 steps
    assert len(fell) >= 3 and all(c.action == 'slow' for c in fell)
    steps_down = fell[-1].step - fell[0].step + 1
    back = _feed(pacer, [0] * 400, start=30)
    rose = [c for c in back if c.action == 'recover']
    assert pacer.factor == 1.0 and len(rose) == len(fell)  # one step up per step down
    # each step up waits one window of on-time answers: at most a window more per change
    assert rose[-1].step - 30 <= steps_down + 25 * len(fell)


def test_the_factor_does_not_fall_below_its_floor():
    pacer = OverloadPacer('slow', 1.0, min_factor=0.1)
    _feed(pacer, [5] * 500)
    assert pacer.factor == pytest.approx(0.1)


def test_stop_ends_at_the_first_overload_and_warn_only_reports():
    stop = OverloadPacer('stop', 1.0)
    assert _feed(stop, [0] * 30) == []
    (change,) = _feed(stop, [3] * 30)
    assert change.action == 'stop' and stop.stopped and stop.factor == 1.0
    warn = OverloadPacer('warn', 1.0, window=10)
    changes = _feed(warn, [1] * 100)
    assert changes and {c.action for c in changes} == {'warn'} and warn.factor == 1.0


def test_bad_policies_are_refused():
    with pytest.raises(ValueError, match='on_overload: must be one of slow, stop, warn'):
        OverloadPacer('faster', 1.0)
    with pytest.raises(ValueError, match='real_time_factor: must be positive'):
        OverloadPacer('slow', 0.0)


def _machine(pacer: OverloadPacer, steps: int, capacity: float) -> list[bool]:
    """A host that keeps up only below ``capacity`` times the nominal real-time factor: every
    answer is a period late while the factor is above it."""
    late = []
    for k in range(steps):
        lateness = 1 if pacer.factor > capacity * pacer.nominal else 0
        late.append(bool(lateness))
        pacer.observe(k, lateness)
    return late


def test_slow_does_not_settle_into_a_late_window_on_time_window_cycle():
    """The nominal factor is too fast for the host, 0.7 of it is not: the pacer slows, and
    each recovery to the nominal factor fails. Without hysteresis that is a cycle of 25 late
    and 25 on-time steps (half the steps late, forever); with it, every failed recovery doubles
    the wait, so the late steps thin out."""
    pacer = OverloadPacer('slow', 1.0, covered_delay=1)
    late = _machine(pacer, 6000, capacity=0.8)
    assert sum(late[:100]) >= 25  # it was overloaded, and acted
    assert sum(late[3000:]) <= 0.05 * 3000
    recoveries = [c.step for c in pacer.changes if c.action == 'recover']
    gaps = np.diff(recoveries)
    # each wait longer than the last, up to the cap
    assert len(gaps) >= 3 and np.all(np.diff(gaps) >= 0) and gaps[-1] >= 16 * gaps[0]
    assert pacer.recover_wait <= pacer.max_wait


def test_a_recovery_that_holds_resets_the_wait():
    """Hysteresis does not keep a recovered world slow: once the load is gone, a recovery
    holds and the next one waits the nominal ``recover_after`` again."""
    pacer = OverloadPacer('slow', 1.0, covered_delay=1)
    _machine(pacer, 800, capacity=0.8)
    assert pacer.recover_wait > pacer.recover_after
    _machine(pacer, 3000, capacity=2.0)  # the host is free again
    assert pacer.factor == 1.0 and pacer.recover_wait == pacer.recover_after


def test_the_world_holds_a_step_rather_than_apply_a_force_later_than_covered():
    """``slow``: a force later than the design covers is never applied (the world waits a
    tick for it), also within the settle steps after a change, when the pacer does not
    decide again; ``warn`` goes on (links may break), a stopped run does not step."""
    pacer = OverloadPacer('slow', 1.0, covered_delay=1, window=25)
    assert not pacer.holds(0) and not pacer.holds(1)
    assert pacer.observe(3, 2) is not None and pacer.holds(2)
    assert pacer.observe(4, 3) is None and pacer.holds(3)  # settling: no decision, held
    assert not OverloadPacer('warn', 1.0, covered_delay=1).holds(5)
    stop = OverloadPacer('stop', 1.0, covered_delay=1)
    assert stop.observe(0, 2).action == 'stop' and not stop.holds(2)

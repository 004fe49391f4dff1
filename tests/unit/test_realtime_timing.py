"""Realtime timing: the compute delay from the measured latency, intermittent lateness in the
sampled loop, and its validation (docs/design.md, "Realtime")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.simulate import simulate
from swarm_teleop_core.validation import Lateness, MEASURED_LATENCY_P99, realtime_timing, \
    validate_lateness

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')


def test_compute_delay_is_the_periods_a_p99_force_misses():
    assert realtime_timing(0.02)[0] == 0  # 18.6 ms: within the period, applied at its tick
    assert MEASURED_LATENCY_P99 < 0.02
    assert realtime_timing(0.02, 0.0453)[0] == 2  # N = 48's p99: two ticks missed
    assert realtime_timing(0.01, 0.0186)[0] == 1
    assert realtime_timing(0.02)[1] == Lateness()
    with pytest.raises(ValueError, match='period: must be positive'):
        realtime_timing(0.0)
    with pytest.raises(ValueError, match='latency_p99: must be non-negative'):
        realtime_timing(0.02, -1.0)


def test_lateness_patterns():
    lateness = Lateness(fraction=0.2, burst=1.0)
    masks = lateness.masks(400, 6, 0.02)
    each, together, burst = masks.values()
    assert all(m.shape == (401, 6) and m.dtype == bool for m in masks.values())
    assert each.mean() == pytest.approx(0.2, abs=0.03)
    assert not np.all(each == each[:, :1])  # slaves late on their own
    assert np.all(together == together[:, :1]) and together[:, 0].mean() == \
        pytest.approx(0.2, abs=0.05)
    rows = np.flatnonzero(burst.all(axis=1))
    assert burst.sum() == 50 * 6 and rows[0] == 200 and np.all(np.diff(rows) == 1)
    again = Lateness(fraction=0.2, burst=1.0).masks(400, 6, 0.02)
    assert all(np.array_equal(a, b) for a, b in zip(masks.values(), again.values()))


def test_a_late_force_is_the_one_computed_a_step_earlier():
    calls = []

    def controller(x, v, *relayed):
        k = len(calls)
        calls.append(k)
        u = np.zeros_like(x)
        u[:, 0] = k + 1 + np.arange(len(x))  # distinct per step and slave
        return u, np.zeros(len(x))

    late = np.zeros((6, DEFAULT.n_slaves), dtype=bool)
    late[3, 2] = True
    late[4, :] = True
    run = simulate(DEFAULT, controller, duration=5 * DEFAULT.period, profile=lambda t:
                   np.zeros(2), late=late)
    u = run.u[:, :, 0]
    computed = np.arange(1, 7)[:, None] + np.arange(DEFAULT.n_slaves)[None, :]
    assert u[3, 2] == computed[2, 2] and u[3, 1] == computed[3, 1]
    np.testing.assert_array_equal(u[4], computed[3])
    np.testing.assert_array_equal(u[5], computed[5])
    first = simulate(DEFAULT, controller, duration=DEFAULT.period, late=np.ones((2, 6), bool))
    assert not first.u[0].any()  # nothing computed before t = 0: no force


def test_lateness_validation_can_fail_and_a_realtime_design_passes_it():
    lockstep = make_design(DEFAULT)
    h = lockstep.period
    # the fastest delay-free design rings under a fast square wave when some forces are late
    report = validate_lateness(DEFAULT, lockstep, h, 0, Lateness())
    assert not report['links_kept'] and report['runs'] < 3 * 9
    assert report['failed']['max_link_distance'] >= DEFAULT.radius
    compute_delay, lateness = realtime_timing(h)
    realtime = make_design(DEFAULT, compute_delay=compute_delay, lateness=lateness)
    again = validate_lateness(DEFAULT, realtime, h, 0, lateness)
    assert again['links_kept'] and again['failed'] is None
    assert again['runs'] == 3 * 9 and len(again['patterns']) == 3
    # every force a period late all the time: outside what it was validated for, and lost
    always = validate_lateness(DEFAULT, realtime, h, 0, Lateness(fraction=1.0, burst=8.0))
    assert not always['links_kept']


def test_a_realtime_design_is_validated_for_lateness_and_says_so():
    compute_delay, lateness = realtime_timing(DEFAULT.period)
    design = make_design(DEFAULT, compute_delay=compute_delay, lateness=lateness)
    assert design.feasible and design.validation['links_kept']
    assert design.validation['lateness']['links_kept']
    assert (design.compute_delay_steps, design.covered_lateness_steps) == (0, 1)
    assert (design.late_fraction_covered, design.late_burst_covered) == (0.2, 1.0)
    lockstep = make_design(DEFAULT)
    assert lockstep.covered_lateness_steps == 0
    assert design.following['follow_speed'] >= 0.5 * lockstep.following['follow_speed']

"""Realtime timing: the compute delay from the measured latency, intermittent lateness in the
sampled loop, and its validation (docs/design.md, "Realtime")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.analysis import delayed_closed_loop
from swarm_teleop_core.simulate import fractional_split, simulate
from swarm_teleop_core.validation import covered_latency, expected_real_time_factor, \
    input_delay_periods, Lateness, MEASURED_LATENCY_P99, realtime_timing, validate_lateness
from swarm_teleop_core.world.pacer import admitted_late_steps, longest_admitted_run, \
    OverloadPacer

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')


def test_compute_delay_is_the_periods_a_p99_force_misses():
    assert realtime_timing(0.02)[0] == 0  # 18.6 ms: within the period, applied at its tick
    assert MEASURED_LATENCY_P99 < 0.02
    # later than the period: the pacer slows the world until the forces are in time, so the
    # simulated world never sees a sustained delay; it costs real time instead
    assert realtime_timing(0.02, 0.0453)[0] == 0
    assert realtime_timing(0.01, 0.0186)[0] == 0
    assert expected_real_time_factor(0.02, 0.0186) == 1.0
    assert expected_real_time_factor(0.02, 0.04) == pytest.approx(0.5)
    assert realtime_timing(0.02)[1] == Lateness()
    with pytest.raises(ValueError, match='period: must be positive'):
        realtime_timing(0.0)
    with pytest.raises(ValueError, match='latency_p99: must be non-negative'):
        realtime_timing(0.02, -1.0)


def test_lateness_patterns():
    lateness = Lateness(fraction=0.2, burst=1.0)
    masks = lateness.masks(400, 6, 0.02)
    each, together, burst, _pacer = masks.values()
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
    assert not report['links_kept'] and report['runs'] < 4 * 9
    assert report['failed']['max_link_distance'] >= DEFAULT.radius
    compute_delay, lateness = realtime_timing(h)
    realtime = make_design(DEFAULT, compute_delay=compute_delay, lateness=lateness)
    again = validate_lateness(DEFAULT, realtime, h, 0, lateness)
    assert again['links_kept'] and again['failed'] is None
    assert again['runs'] == 4 * 9 and len(again['patterns']) == 4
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


def test_the_lateness_validated_covers_what_the_pacer_admits():
    """The pacer's own thresholds: the steady pattern it lets through forever, one more late
    step a window and it acts; the longest run it lets through before acting twice."""
    lateness = Lateness()
    h = DEFAULT.period
    pattern = list(lateness.masks(400, DEFAULT.n_slaves, h).values())[3]
    late = pattern.any(axis=1)
    assert np.array_equal(late, pattern.all(axis=1))  # every slave at once
    pacer = OverloadPacer('slow', 1.0)
    for step in range(25):  # a full window on time first
        assert pacer.observe(step, 0) is None
    assert all(pacer.observe(25 + k, int(x)) is None for k, x in enumerate(late))
    assert late[:25].sum() == admitted_late_steps() >= 1
    more = late.copy()
    more[np.flatnonzero(~late)[::25]] = True  # one more late step in every window
    pacer = OverloadPacer('slow', 1.0)
    for step in range(25):
        pacer.observe(step, 0)
    decisions = [pacer.observe(25 + k, int(x)) for k, x in enumerate(more)]
    assert any(d is not None and d.action == 'slow' for d in decisions)
    # a burst: every step late from step 50 on; the second decision comes at the run's end
    pacer = OverloadPacer('slow', 1.0)
    acted = [k for k in range(200) if pacer.observe(k, int(k >= 50)) is not None]
    assert acted[1] - 50 + 1 == longest_admitted_run()
    for period in (0.005, 0.02, 0.05):
        assert lateness.burst_steps(period) >= longest_admitted_run()
        burst = list(lateness.masks(400, 2, period).values())[2]
        assert burst.all(axis=1).sum() >= longest_admitted_run()


def test_a_fractional_input_delay_of_half_a_period_on_point_masses():
    """Hand-derived: over step k the force of step k - 1 for h/2, then that of step k:
    v_k+1 = v_k + h (u_k-1 + u_k) / 2m, x_k+1 = x_k + h v_k + h^2 (3 u_k-1 + u_k) / 8m."""
    h, m = DEFAULT.period, DEFAULT.masses

    def controller(x, v, *relayed):
        k = int(round(controller.calls))
        controller.calls += 1
        u = np.zeros_like(x)
        u[:, 0] = (k + 1.0) * (1.0 + np.arange(len(x)))
        return u, np.zeros(len(x))
    controller.calls = 0
    run = simulate(DEFAULT, controller, duration=4 * h, profile=lambda t: np.zeros(2),
                   compute_delay=0.5)
    u = run.u[:, :, 0]
    x, v = DEFAULT.positions[:, 0].copy(), DEFAULT.velocities[:, 0].copy()
    old = np.zeros_like(x)
    for k in range(4):
        np.testing.assert_allclose(run.x[k, :, 0], x, atol=1e-12)
        np.testing.assert_allclose(run.v[k, :, 0], v, atol=1e-12)
        x = x + h * v + h * h * (3 * old + u[k]) / (8 * m)
        v = v + h * (old + u[k]) / (2 * m)
        old = u[k]
    np.testing.assert_allclose(run.u[:, :, 0], (np.arange(5)[:, None] + 1.0) *
                               (1.0 + np.arange(DEFAULT.n_slaves))[None, :])
    assert fractional_split(0.5, 0.02, 0.0005) == (0, pytest.approx(0.01))
    assert fractional_split(2.31, 0.02, 0.0005) == (2, pytest.approx(0.0065))  # rounded up
    assert fractional_split(1.0, 0.02, 0.0005) == (1, 0.0)


def test_the_linearised_loop_with_a_fractional_delay_is_the_sampled_one():
    """delayed_closed_loop with c + a = 1.3 steps a linear law exactly as simulate does."""
    rng = np.random.default_rng(3)
    n, d = DEFAULT.n_slaves, DEFAULT.dim
    size = n * d
    jx, jv = -0.5 * rng.random((size, size)), -0.3 * np.eye(size)

    def controller(x, v, *relayed):
        return (jx @ x.ravel() + jv @ v.ravel()).reshape(n, d), np.zeros(n)
    delay = 1.3
    run = simulate(DEFAULT, controller, duration=8 * DEFAULT.period,
                   profile=lambda t: np.zeros(d), compute_delay=delay)
    T = delayed_closed_loop(jx, jv, DEFAULT.masses, d, DEFAULT.period, 0, delay)
    assert T.shape == (6 * size, 6 * size)  # x_k, x_k-1, x_k-2, v_k, v_k-1, v_k-2

    def state(k):
        return np.concatenate([run.x[k - j].ravel() for j in range(3)] +
                              [run.v[k - j].ravel() for j in range(3)])
    for k in range(3, 7):
        np.testing.assert_allclose(T @ state(k), state(k + 1), rtol=1e-9, atol=1e-12)


def test_input_delay_and_covered_latency():
    assert input_delay_periods(0.02, 0.02, 0.009, 0.02) == pytest.approx(2.45)
    assert covered_latency(0.01) == pytest.approx(0.0145)
    with pytest.raises(ValueError, match='input delay'):
        input_delay_periods(0.02, -0.01)
    with pytest.raises(ValueError, match='period'):
        input_delay_periods(0.0, 0.01)

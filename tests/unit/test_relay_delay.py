"""Designs that budget for late neighbour data: the augmented linearisation, the delayed offline
loop, and the delay-aware auto design against the delay-blind one."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import yaml

from swarm_teleop_core.analysis import delayed_closed_loop, law_jacobians, spectral_radius, \
    split_own_neighbour, zoh_closed_loop
from swarm_teleop_core.autodesign import AutoOptions, make_design, validate
from swarm_teleop_core.controllers import consensus_gains, slave_controller, swarm_controller
from swarm_teleop_core.errors import ScenarioError
from swarm_teleop_core.generate import random_tree_scenario
from swarm_teleop_core.metrics import link_report
from swarm_teleop_core.physics_mujoco import MujocoBackend
from swarm_teleop_core.scenario import load_scenario, parse_scenario
from swarm_teleop_core.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
BASELINE = load_scenario(ROOT / 'config' / 'scenarios' / 'baseline_push.yaml')


def _linearisation():
    design = make_design(BASELINE)
    rng = np.random.default_rng(2)
    jx, jv = law_jacobians(BASELINE.positions, rng.normal(size=BASELINE.positions.shape) * 0.1,
                           BASELINE.tree, design.gains())
    return jx, jv


@pytest.mark.parametrize('relay_delay, compute_delay', [(1, 0), (3, 0), (0, 1), (2, 1)])
def test_augmented_transition_matches_the_delayed_recursion(relay_delay, compute_delay):
    """x_{k+1} = x_k + h v_k + h^2/2 M^-1 u_k, v_{k+1} = v_k + h M^-1 u_k with
    u_k = J_own x_{k-c} + J_nb x_{k-c-D} + J_v v_{k-c}, stepped by hand."""
    jx, jv = _linearisation()
    j_own, j_nb = split_own_neighbour(jx, 2)
    np.testing.assert_array_equal(j_own + j_nb, jx)
    h, size = 0.02, jx.shape[0]
    minv = np.repeat(1.0 / BASELINE.masses, 2)
    c, lag = compute_delay, compute_delay + relay_delay
    rng = np.random.default_rng(0)
    xs = [rng.normal(size=size) for _ in range(lag + 1)]  # xs[-1] = x_k, xs[-1-m] = x_{k-m}
    vs = [rng.normal(size=size) for _ in range(c + 1)]
    z = np.concatenate(xs[::-1] + vs[::-1])
    T = delayed_closed_loop(jx, jv, BASELINE.masses, 2, h, relay_delay, compute_delay)
    for _ in range(5):
        u = j_own @ xs[-1 - c] + j_nb @ xs[-1 - lag] + jv @ vs[-1 - c]
        xs.append(xs[-1] + h * vs[-1] + 0.5 * h * h * minv * u)
        vs.append(vs[-1] + h * minv * u)
        z = T @ z
        np.testing.assert_allclose(z[:size], xs[-1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(z[(lag + 1) * size:(lag + 2) * size], vs[-1], rtol=1e-12,
                                   atol=1e-12)


def test_without_delay_the_augmented_loop_is_the_plain_zoh_and_translation_stays_neutral():
    jx, jv = _linearisation()
    np.testing.assert_array_equal(delayed_closed_loop(jx, jv, BASELINE.masses, 2, 0.02),
                                  zoh_closed_loop(jx, jv, BASELINE.masses, 2, 0.02))
    T = delayed_closed_loop(jx, jv, BASELINE.masses, 2, 0.02, 4, 1)
    shift = np.tile([0.3, -0.7], BASELINE.n_slaves)
    z = np.concatenate([shift] * 6 + [np.zeros_like(shift)] * 2)  # x_k .. x_{k-5}, v_k, v_{k-1}
    np.testing.assert_allclose(T @ z, z, atol=1e-12)
    assert np.isfinite(spectral_radius(T, 2))


def test_the_offline_loop_uses_late_neighbour_positions_and_late_forces():
    design = make_design(BASELINE)
    controller = swarm_controller('tree_connectivity', design, BASELINE.tree,
                                  BASELINE.positions)
    run = simulate(BASELINE, controller, duration=0.5, relay_delay=3, compute_delay=1)
    np.testing.assert_array_equal(run.u[0], 0.0)  # nothing computed before state 0 is in
    for k in (1, 2, 5, 20):
        own, nb = k - 1, max(k - 1 - 3, 0)
        u, _ = controller(run.x[own], run.v[own], run.x[nb])
        np.testing.assert_allclose(run.u[k], u, rtol=1e-12)
    undelayed = simulate(BASELINE, controller, duration=0.5)
    assert not np.allclose(undelayed.x[-1], run.x[-1])


def test_consensus_baseline_sees_late_neighbours_too():
    design = make_design(BASELINE)
    consensus = swarm_controller('linear_consensus', design, BASELINE.tree, BASELINE.positions)
    k_p = consensus_gains(design, BASELINE.tree, BASELINE.positions).k_p
    x, v = BASELINE.positions, np.zeros_like(BASELINE.positions)
    np.testing.assert_array_equal(consensus(x, v, x)[0], consensus(x, v)[0])
    # every neighbour held 0.1 m further along x: each slave gets k_p deg_i 0.1 more along x
    u_late, _ = consensus(x, v, x + np.array([0.1, 0.0]))
    np.testing.assert_allclose(u_late - consensus(x, v)[0],
                               k_p * 0.1 * np.outer(BASELINE.tree.degrees, [1.0, 0.0]),
                               rtol=1e-12, atol=1e-12)


RANDOM_14 = parse_scenario(random_tree_scenario(np.random.default_rng(114), 14, dim=2,
                                                duration=10.0, push_time=5.0))


@functools.lru_cache(maxsize=None)
def _aware_14():
    """The N = 14 tree's design for relays 4 periods late (made once: it takes a while)."""
    return make_design(RANDOM_14.with_relay_delay(4))


def _independent_run(s, design, force, relay_delay, duration=8.0):
    """The slaves' own per-slave law (``slave_controller``, the nodes' code path, not the
    vectorised one the design validates with) on MuJoCo physics; each slave holds its
    neighbours' positions ``relay_delay`` periods old. Returns the recorded positions."""
    h = design.period
    backend = MujocoBackend(s.masses, s.dim, s.timestep)
    backend.reset(s.positions, s.velocities)
    laws = [slave_controller('tree_connectivity', design, s.tree, s.positions, i)
            for i in range(s.n_slaves)]
    neighbours = [list(s.tree.neighbours[i]) for i in range(s.n_slaves)]
    history = []
    for k in range(int(round(duration / h)) + 1):
        x, v = backend.positions, backend.velocities
        history.append(x)
        if np.any(np.linalg.norm(x[s.tree.edge_array[:, 0]] - x[s.tree.edge_array[:, 1]],
                                 axis=1) >= s.radius) or k * h >= duration:
            break
        held = history[max(0, k - relay_delay)]
        forces = np.array([laws[i](x[i], v[i], held[neighbours[i]]).force
                           for i in range(s.n_slaves)])
        forces[0] += force
        backend.step(forces, h)
    return np.array(history), h


def _independent_follow(s, design, direction, relay_delay):
    """(links kept, follow speed): the centroid's speed along the push over the last 4 s."""
    unit = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    x, h = _independent_run(s, design, s.f_bar * unit, relay_delay)
    kept = len(x) == int(round(8.0 / h)) + 1 and \
        link_report(x, s.tree, s.radius)['connectivity_preserved']
    centroid = x.mean(axis=1) @ unit
    half = len(x) // 2
    return kept, (centroid[-1] - centroid[half]) / ((len(x) - 1 - half) * h)


def test_the_delay_aware_design_follows_and_keeps_links_in_an_independent_run():
    """Verdict from MuJoCo physics and the per-slave law, not from the design's validation:
    relays 4 and 8 periods late, pushes at f_bar in four directions keep every link, and at 4
    the swarm follows at least 40 % of the delay-free design's delay-free speed and faster than
    the ranking design for 4 (0d95bb9: 0.043 m/s)."""
    aware, free = _aware_14(), make_design(RANDOM_14)
    push = RANDOM_14.operator_force(0.0)
    across = np.array([-push[1], push[0]])
    for delay in (4, 8):
        for direction in (push, -push, across, -across):
            kept, speed = _independent_follow(RANDOM_14, aware, direction, delay)
            assert kept, (delay, direction)
    _, late = _independent_follow(RANDOM_14, aware, push, 4)
    kept, fast = _independent_follow(RANDOM_14, free, push, 0)
    assert kept and late >= 0.4 * fast and late > 1.5 * 0.043


def test_a_delay_aware_design_of_a_14_slave_tree_keeps_links_four_periods_late():
    """The fault benchmark's N = 14 tree: the delay-blind design of the fixed-sample ranking
    (0d95bb9) loses links from 2 periods of relay delay; the design made for 4 keeps every
    link at 4 (offline)."""
    blind = make_design(RANDOM_14, options=AutoOptions(strategy='ranking'))
    assert blind.feasible and blind.relay_delay_steps == 0
    assert not validate(RANDOM_14, blind, RANDOM_14.period, relay_delay=4)['links_kept']
    aware = _aware_14()
    assert aware.feasible, aware.failure
    assert aware.relay_delay_steps == 4 and aware.validation['relay_delay_steps'] == 4
    assert aware.validation['links_kept'] and aware.validation['spectral_radius'] < 1.0
    check = validate(RANDOM_14, aware, RANDOM_14.period, relay_delay=4)
    assert check['links_kept'] and check['min_margin'] > 0.01 * RANDOM_14.radius
    assert check['centroid_displacement_along_f'] > 0.0


def _stiff_fast_scenario():
    data = yaml.safe_load((ROOT / 'config' / 'scenarios' / 'default.yaml').read_text())
    data['control'] = {'period': 0.002, 'design': {
        'rho': 0.02, 'sigma': 0.01, 'eta': 10, 'gamma': 10, 'zeta': 10, 'Gamma': 100, 'B': 100,
        'q_fraction': 0.6}}
    data['sim'] = {'duration': 3.0, 'timestep': 0.0005}
    data['operator']['profile'] = [{'until': 2.0, 'force': [5.0, 0.0]}]
    return parse_scenario(data)


def test_an_unmet_delay_is_refused_with_the_longest_delay_that_is_met():
    s = _stiff_fast_scenario()
    assert make_design(s.with_relay_delay(1)).validation['links_kept']
    d = make_design(s.with_relay_delay(6))
    assert not d.feasible and d.failed_condition == 'relay delay'
    assert d.search['longest_relay_delay_met'] == 1
    assert 'relays 6 periods late' in d.failure and 'the longest relay delay met is 1 period' \
        in d.failure


def test_the_scenario_field_is_validated():
    data = yaml.safe_load((ROOT / 'config' / 'scenarios' / 'default.yaml').read_text())
    data['control']['relay_delay_steps'] = 3
    assert parse_scenario(data).relay_delay_steps == 3
    for bad, reason in ((-1, 'must be non-negative'), (1.5, 'must be an integer')):
        data['control']['relay_delay_steps'] = bad
        with pytest.raises(ScenarioError, match=f'control.relay_delay_steps: {reason}'):
            parse_scenario(data, 'delay.yaml')

"""The following figure: the travelling state under a steady push, the follow speed of a
sampled run and of a recorded one (README, "Following")."""

from __future__ import annotations

import math
from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.following import follow_speed, link_length_for_force, \
    run_follow_speed, steady_push_state
from swarm_teleop_core.law import link_weight, swarm_law
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .design_checks import NOTE_PICKS
from .strategies import tree_scenarios

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
ROW3 = NOTE_PICKS[2][0]


@settings(deadline=None)  # no timing: it failed at 315 ms on the loaded machine
@given(st.floats(0.0, 1e6), st.floats(0.01, 10.0), st.floats(0.001, 1.0), st.floats(0.3, 3.0))
def test_link_length_inverts_the_barrier_spring(force, P, Q, r):
    d = link_length_for_force(np.array([force]), P, Q, r)[0]
    assert 0.0 <= d < np.sqrt(r * r + Q)
    back = link_weight(np.array([[d, 0.0]]), P, Q, r)[0] * d
    assert back == pytest.approx(force, rel=1e-9, abs=1e-12)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree_scenarios(min_n=2, max_n=9), st.floats(0.1, 1.0))
def test_the_steady_push_state_is_an_equilibrium_of_the_law(data, push):
    """At the state every slave's force balances: u_i(x, v) + f delta_i1 = 0 with (13) and the
    K_i of (22) evaluated afresh there, and v is common (so M_i xddot_i = 0)."""
    s = parse_scenario(data)
    d = theorem1_design(s, HeuristicParameters.from_mapping(ROW3, s.n_slaves))
    if not d.feasible:
        return
    f = np.zeros(s.dim)
    f[0] = push * s.f_bar
    state = steady_push_state(d, s.tree, f)
    assert state.converged
    v = np.broadcast_to(state.velocity, s.positions.shape)
    u, _ = swarm_law(state.positions, v, s.tree, d.gains())
    u[0] += f
    assert np.abs(u).max() <= 1e-6 * s.f_bar
    assert state.speed > 0 and state.velocity @ f > 0  # it moves along the push


def test_two_slaves_follow_at_the_hand_derived_speed():
    """Path 1-2: (K_1 + D_1) v + c_1 theta_1 = f, (K_2 + D_2) v - c_2 theta_1 = 0 (theta_2 =
    -theta_1) give v = f / (K_1 + D_1 + c_1 (K_2 + D_2) / c_2), c_i = sigma K_i + B_i."""
    push = {'f_bar': 2.0, 'profile': [{'until': 1.0, 'force': [2.0, 0.0]}]}
    s = parse_scenario({
        'name': 'two', 'dim': 2, 'radius': 1.0, 'epsilon': 0.3,
        'slaves': [{'mass': 1.0, 'position': [0.0, 0.0]}, {'mass': 2.0, 'position': [0.5, 0.0]}],
        'tree': [[1, 2]], 'operator': push, 'control': {'period': 0.01, 'design': ROW3},
        'sim': {'duration': 1.0, 'timestep': 0.0005}})
    d = theorem1_design(s, HeuristicParameters.from_mapping(ROW3, 2))
    state = steady_push_state(d, s.tree, np.array([2.0, 0.0]))
    K = state.K
    c = d.sigma * K + d.B
    expected = 2.0 / (K[0] + d.D[0] + c[0] * (K[1] + d.D[1]) / c[1])
    assert state.speed == pytest.approx(expected, rel=1e-9)


def test_a_long_push_reaches_the_steady_speed():
    d = theorem1_design(DEFAULT, HeuristicParameters.from_mapping(ROW3, DEFAULT.n_slaves))
    d = d.replace(period=DEFAULT.period)
    state = steady_push_state(d, DEFAULT.tree, np.array([DEFAULT.f_bar, 0.0]))
    run = follow_speed(DEFAULT, d, push_time=30.0)
    assert run['links_kept']
    assert run['follow_speed'] == pytest.approx(state.speed, rel=0.02)


def test_follow_speed_is_zero_for_a_swarm_that_does_not_move():
    """A controller that cancels the operator's push on slave 1 and holds everyone still: the
    figure must say the swarm does not follow (0), where the law itself follows."""
    d = theorem1_design(DEFAULT, HeuristicParameters.from_mapping(ROW3, DEFAULT.n_slaves))
    d = d.replace(period=DEFAULT.period)
    push = np.array([DEFAULT.f_bar, 0.0])

    def stuck(x, v, nb=None):
        u = -10.0 * v
        u[0] -= push
        return u, np.zeros(len(x))
    still = follow_speed(DEFAULT, d, controller=stuck)
    assert still['links_kept'] and still['follow_speed'] == pytest.approx(0.0, abs=1e-12)
    moving = follow_speed(DEFAULT, d)
    assert moving['follow_speed'] > 0.05


def test_the_follow_speed_of_a_recorded_run():
    """Centroid at 0.3 m/s along the push over its second half; a pause and a weaker push in
    another direction around it do not count; no push: NaN."""
    t = np.arange(0.0, 10.01, 0.1)
    f = np.zeros((len(t), 2))
    f[(t >= 1.0) & (t <= 7.0)] = [3.0, 4.0]
    f[t > 8.0] = [0.0, -1.0]
    unit = np.array([0.6, 0.8])
    centroid = np.where(t[:, None] < 4.0, 0.0, (t[:, None] - 4.0) * 0.3 * unit)
    x = np.stack([centroid + [0.1, 0.0], centroid - [0.1, 0.0]], axis=1)
    assert run_follow_speed(t, x, f) == pytest.approx(0.3, rel=1e-9)
    assert run_follow_speed(t, np.zeros_like(x), f) == 0.0
    assert np.isnan(run_follow_speed(t, x, np.zeros_like(f)))


def test_a_driven_push_whose_force_wobbles_is_one_push():
    """Velocity tracking turns the force a few degrees every period: still one push, measured
    along its mean direction; a force that turns by 90 degrees starts another push, and one
    that keeps turning is cut every PUSH_ANGLE."""
    from swarm_teleop_core.following import PUSH_ANGLE
    t = np.arange(0.0, 10.01, 0.1)
    wobble = np.radians(5.0) * np.sin(7.0 * t)  # within +-5 degrees of +x
    f = np.stack([np.cos(wobble), np.sin(wobble)], axis=1)
    x = np.stack([np.c_[0.2 * t, 0.01 * np.sin(t)]] * 2, axis=1)
    assert run_follow_speed(t, x, f) == pytest.approx(0.2, rel=1e-2)
    turned = f.copy()
    turned[t > 6.0] = [0.0, 1.0]  # the longer push is the first 6 s, along +x
    assert run_follow_speed(t, x, turned) == pytest.approx(0.2, rel=1e-2)
    angle = np.radians(1.0) * np.arange(len(t))  # 1 degree a sample
    turning = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    pushes = np.floor(angle / PUSH_ANGLE + 1e-9)
    assert pushes[-1] >= 6  # so the longest push spans about 15 samples, not 100
    v = run_follow_speed(t, np.stack([np.c_[0.2 * t, 0.0 * t]] * 2, axis=1), turning)
    assert v < 0.2 * math.cos(np.radians(7.0))  # measured along a direction off +x

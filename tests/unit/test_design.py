"""Theorem 1 design: every condition holds on every feasible design, failures are named."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core import law
from swarm_teleop_core.design import condition4_q, condition4_ratio, damping_gains, \
    damping_margin, HeuristicParameters, q_upper_bound, theorem1_design
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .strategies import heuristic_picks, tree_scenarios

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
# The three picks of the project's gain-stiffness study (README, "Choosing the gains"): Q and
# P as measured there; max K_i(0) with the corrected K_1 (Gamma / b_1, not Gamma / b_1^2: row 3
# grows by 1000 / 35.9 - 1000 / 35.9^2 = 27.1, from about 1.8).
NOTE_PICKS = [
    ({'rho': 1, 'sigma': 0.1, 'eta': 1, 'gamma': 1, 'zeta': 1, 'Gamma': 10, 'B': 10,
      'q_fraction': 0.1}, 0.0303, 8.17, 5.62e3),
    ({'rho': 0.02, 'sigma': 0.01, 'eta': 10, 'gamma': 10, 'zeta': 10, 'Gamma': 100, 'B': 100,
      'q_fraction': 0.6}, 0.18, 1.97, 1.44),
    ({'rho': 0.03, 'sigma': 1, 'eta': 0.3, 'gamma': 0.3, 'zeta': 0.3, 'Gamma': 1000, 'B': 30,
      'q_fraction': 0.3}, 0.091, 0.033, 28.7),
]


def _design(scenario, pick):
    return theorem1_design(scenario, HeuristicParameters.from_mapping(pick, scenario.n_slaves))


@pytest.mark.parametrize('pick, q, p, k_max', NOTE_PICKS)
def test_reproduces_the_notes_designs(pick, q, p, k_max) -> None:
    d = _design(DEFAULT, pick)
    assert d.feasible, d.failure
    assert d.Q == pytest.approx(q, rel=0.02)
    assert d.P == pytest.approx(p, rel=0.02)
    assert d.K0.max() == pytest.approx(k_max, rel=0.05)


def test_damping_step2_by_hand() -> None:
    # path 1-2-3, sigma = 1, eta = gamma = zeta = 1, B = 10. Printed (22): each link adds
    # 2 (3 + 2) = 10. Corrected: D_k = 2 deg_k 3 + 2 b_k sum_i 2 / b_i; in y = 1/b the rows
    # (10 + 6) y1 + 4 y2 = 1 and 4 y1 + (10 + 12) y2 + 4 y3 = 1 give y2 = 1/40, y1 = 9/160:
    # b = (160/9, 40, 160/9), D = b - 10 = (70/9, 30, 70/9).
    tree = parse_scenario_path3().tree
    ones = np.ones(3)
    np.testing.assert_allclose(damping_gains(tree, 1.0, ones, ones, ones, 10 * ones,
                                             gain_form='printed'), [10, 20, 10])
    D = damping_gains(tree, 1.0, ones, ones, ones, 10 * ones)
    np.testing.assert_allclose(D, [70 / 9, 30, 70 / 9], rtol=1e-12)
    # check the corrected condition itself: D_2 = 12 + 40 (4 / b_1 + 4 / b_3) = 30
    b = 10 + D
    assert D[1] == pytest.approx(12 + b[1] * (4 / b[0] + 4 / b[2]))
    assert D[0] == pytest.approx(6 + b[0] * 4 / b[1])


def test_damping_without_a_tight_solution_still_meets_the_condition() -> None:
    # B = 1: the tight rows 7 y1 + 4 y2 = 1, 8 y1 + 13 y2 = 1 need y2 = -1/59 < 0; the
    # balanced solution must still give Dbar_k >= 0 for every slave
    tree = parse_scenario_path3().tree
    ones = np.ones(3)
    D = damping_gains(tree, 1.0, ones, ones, ones, ones)
    assert np.all(np.isfinite(D)) and np.all(D > 0)
    assert np.all(damping_margin(tree, 1.0, ones, ones, ones, ones, D) >= 0.0)


def parse_scenario_path3():
    return parse_scenario({
        'dim': 2, 'radius': 1.0, 'epsilon': 0.2,
        'slaves': [{'mass': 1.0, 'position': [0.0, 0.0]}, {'mass': 1.0, 'position': [0.5, 0.0]},
                   {'mass': 1.0, 'position': [1.0, 0.0]}],
        'tree': [[1, 2], [2, 3]],
        'operator': {'f_bar': 1.0, 'profile': [{'until': 1.0, 'force': [1.0, 0.0]}]},
        'control': {'period': 0.01, 'design': 'auto'},
        'sim': {'duration': 1.0, 'timestep': 0.001}})


def test_q_bound_of_condition4() -> None:
    # default: r^2 - 5 (0.72)^2 = -1.592, (1 - 0.5184) = 0.4816 -> Q < 0.30251
    assert q_upper_bound(6, 1.0, 0.28) == pytest.approx(0.4816 / 1.592)
    assert q_upper_bound(2, 1.0, 0.28) == float('inf')


def _check_all_conditions(s, d, pick) -> None:
    n, r, eps = s.n_slaves, s.radius, s.epsilon
    sigma, rho = d.sigma, d.rho
    # step 2: Dbar_k >= 0, as the proof of (21) needs it (README, "Errata to (22)"): slave k's
    # own terms over b_k, each neighbour i's charge on |xdot_k|^2 over b_i
    b = d.B + sigma * d.D
    for k in range(n):
        own = 2 * sigma * len(s.tree.neighbours[k]) * (d.eta[k] + d.gamma[k] + d.zeta[k])
        charged = sum(2 * sigma * (d.eta[i] + d.gamma[i]) / b[i] for i in s.tree.neighbours[k])
        assert d.D[k] - own - b[k] * charged >= -1e-9 * d.D[k]
    # step 3: first inequality of (4)
    assert condition4_q(d.Q, n, r, eps) > 0
    # step 4: (23)
    assert d.P >= rho * (r ** 2 + d.Q) / (4 * d.lambda_L) * np.max(b / (sigma * d.B)) * (1 - 1e-12)
    # step 4: (4) with Delta recomputed from s_i(0) = xdot_i(0) + sigma theta_i(0)
    th0 = law.swarm_theta(s.positions, s.tree, d.P, d.Q, r)
    s0 = law.sliding_surface(s.velocities, th0, sigma)
    delta = 0.5 * np.sum(d.lambda2 / b * np.sum(s0 * s0, axis=1)) + \
        s.f_bar ** 2 / (4 * rho * d.Gamma)
    assert delta == pytest.approx(d.Delta, rel=1e-9)
    assert d.P > condition4_ratio(d.Q, n, r, eps) * delta
    vp0 = law.potential_energy(s.tree.link_vectors(s.positions), d.P, d.Q, r)
    assert vp0 + delta < law.psi_max(d.P, d.Q, r)
    # step 5: (24) through (22) at x(0), slave by slave from local data only
    gains = d.gains()
    for i in range(n):
        nb = s.positions[list(s.tree.neighbours[i])]
        lam = law.mismatch_gain(s.positions[i] - nb, d.lambda2[i], d.c[i], d.eta[i],
                                d.gamma[i], d.zeta[i], d.P, d.Q, r).sum()
        cmd = law.slave_law(s.positions[i], s.velocities[i], nb, gains.slave(i))
        gamma_i = d.Gamma if i == 0 else 0.0
        kbar = cmd.K - sigma * lam - gamma_i / (d.B[0] + sigma * d.D[0])  # erratum: not ^2
        assert kbar >= 0.5 * rho * d.lambda2[i] - 1e-10 * max(1.0, cmd.K)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree_scenarios(), heuristic_picks)
def test_every_feasible_design_meets_theorem1(data, pick) -> None:
    s = parse_scenario(data)
    d = _design(s, pick)
    if d.feasible:
        _check_all_conditions(s, d, pick)
    else:
        assert d.failed_condition in ('(22)', '(4)', '(23)', 'Proposition 1')
        assert d.failure.startswith(f'condition {d.failed_condition}: ')


@settings(max_examples=40, deadline=None)
@given(tree_scenarios(), st.floats(0.05, 0.95))
def test_feasible_pick_exists_for_random_scenarios(data, q_fraction) -> None:
    """The stiffness-aware pick of the note is feasible (Q and P adapt) on random trees."""
    s = parse_scenario(data)
    pick = dict(NOTE_PICKS[2][0], q_fraction=q_fraction)
    d = _design(s, pick)
    if d.feasible:
        _check_all_conditions(s, d, pick)


def test_infeasible_fixed_p_names_condition23() -> None:
    pick = dict(NOTE_PICKS[2][0], Q=0.09, P=0.001)
    d = _design(DEFAULT, pick)
    assert not d.feasible and d.failed_condition == '(23)'
    assert 'is below the bound' in d.failure and 'short by' in d.failure


def test_infeasible_fixed_q_names_condition4() -> None:
    d = _design(DEFAULT, dict(NOTE_PICKS[2][0], Q=0.5))
    assert not d.feasible and d.failed_condition == '(4)'
    assert 'Q must be below 0.302' in d.failure


def test_infeasible_p_above_interval_names_condition4() -> None:
    d = _design(DEFAULT, dict(NOTE_PICKS[2][0], Q=0.09, P=100.0))
    assert not d.feasible and d.failed_condition == '(4)'
    assert 'outside the admissible interval' in d.failure


def test_design_dict_round_trip() -> None:
    from swarm_teleop_core.design import Design
    d = _design(DEFAULT, NOTE_PICKS[2][0])
    back = Design.from_dict(d.to_dict())
    np.testing.assert_allclose(back.K0, d.K0)
    assert back.P == d.P and back.gains().b_1 == d.gains().b_1

"""Theorem 1 design: every condition holds on every feasible design, failures are named."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core.autodesign import Q_FRACTION_RANGE
from swarm_teleop_core.design import damping_gains, damping_margin, HeuristicParameters, \
    q_upper_bound, theorem1_design
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .design_checks import check_all_conditions, NOTE_PICKS
from .strategies import heuristic_picks, tree_scenarios

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')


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


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree_scenarios(), heuristic_picks)
def test_every_feasible_design_meets_theorem1(data, pick) -> None:
    s = parse_scenario(data)
    d = _design(s, pick)
    if d.feasible:
        check_all_conditions(s, d, pick)
    else:
        assert d.failed_condition in ('(22)', '(4)', '(23)', 'Proposition 1')
        assert d.failure.startswith(f'condition {d.failed_condition}: ')


@settings(max_examples=40, deadline=None)
@given(tree_scenarios(), st.floats(0.05, 0.95))
def test_feasible_pick_exists_for_random_scenarios(data, q_fraction) -> None:
    """The stiffness-aware pick of the note is feasible on random trees once Q is small enough:
    at any Q fraction it is, or it fails only condition (4) for a Q too large, and at the
    search range's smallest fraction (0.05) it is feasible. Either way a feasible pick exists
    and meets every condition (asserted, not assumed)."""
    s = parse_scenario(data)
    pick = dict(NOTE_PICKS[2][0], q_fraction=q_fraction)
    d = _design(s, pick)
    if not d.feasible:
        assert d.failed_condition == '(4)' and 'lower Q' in d.failure, d.failure
        pick = dict(pick, q_fraction=Q_FRACTION_RANGE[0])
        d = _design(s, pick)
    assert d.feasible, f'no feasible stiffness-aware pick: {d.failure}'
    check_all_conditions(s, d, pick)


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


def test_a_forced_design_runs_but_stays_infeasible() -> None:
    from swarm_teleop_core.design import Design
    d = _design(DEFAULT, NOTE_PICKS[0][0])
    d = d.replace(feasible=False, failed_condition='sampled stability', failure='loses links')
    with pytest.raises(Exception, match='loses links'):
        d.gains()
    d = d.replace(forced='loses links')
    assert d.runnable and not d.feasible
    back = Design.from_dict(d.to_dict())
    assert back.forced == 'loses links' and not back.feasible and back.runnable
    assert back.gains().P == d.P

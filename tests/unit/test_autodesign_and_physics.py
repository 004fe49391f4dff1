"""Auto design: Theorem 1 holds, and the sampled loop keeps every link in an independent run."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, HealthCheck, settings
import numpy as np
import pytest

from swarm_teleop_core.analysis import sampled_spectral_radius
from swarm_teleop_core.autodesign import auto_design, AutoOptions
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.following import follow_speed
from swarm_teleop_core.metrics import displacement_along, link_report
from swarm_teleop_core.physics import PointMassBackend
from swarm_teleop_core.physics_mujoco import MujocoBackend
from swarm_teleop_core.scenario import load_scenario, parse_scenario
from swarm_teleop_core.simulate import simulate

from .strategies import tree_scenarios
from .design_checks import check_all_conditions, NOTE_PICKS

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')


def test_default_auto_design_is_validated_at_its_period() -> None:
    d = auto_design(DEFAULT)
    assert d.feasible and d.period == DEFAULT.period
    check_all_conditions(DEFAULT, d, None)
    assert d.validation['links_kept'] and d.validation['spectral_radius'] < 1.0
    # it follows the operator at least as far as the note's stiffness-aware pick
    assert d.validation['centroid_displacement_along_f'] > 1.5
    # and at least as fast as the fixed-sample ranking of 0d95bb9 did (0.465 m/s)
    assert d.validation['follow_speed'] >= 0.465
    assert d.following['follow_speed'] >= 0.465 and d.following['links_kept']


def test_random_tree_14_design_follows_much_faster_than_the_ranking() -> None:
    """The ranking of fixed samples by f_bar / sum(K_i(0) + D_i) followed at 0.059 m/s."""
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'random_tree_14.yaml')
    d = auto_design(s)
    assert d.feasible and d.validation['links_kept']
    check_all_conditions(s, d, None)
    ranking = auto_design(s, options=AutoOptions(strategy='ranking'))
    fast = follow_speed(s, d)
    slow = follow_speed(s, ranking)
    assert fast['links_kept'] and slow['links_kept']
    assert fast['follow_speed'] > 2.0 * slow['follow_speed']


def test_default_design_runs_in_mujoco_and_follows_then_synchronises() -> None:
    d = auto_design(DEFAULT)
    controller = swarm_controller('tree_connectivity', d, DEFAULT.tree, DEFAULT.positions)
    backend = MujocoBackend(DEFAULT.masses, DEFAULT.dim, DEFAULT.timestep)
    run = simulate(DEFAULT, controller, backend=backend)
    report = link_report(run.x, DEFAULT.tree, DEFAULT.radius)
    assert report['connectivity_preserved']
    assert displacement_along(run.x, np.array([1.0, 0.0])) > 1.0
    assert report['sync_error_final'] < 0.05
    assert np.abs(run.v[-1]).max() < 0.05


def test_naive_pick_diverges_when_sampled_and_is_flagged_by_spectral_radius() -> None:
    from swarm_teleop_core.design import HeuristicParameters, theorem1_design
    d = theorem1_design(DEFAULT, HeuristicParameters.from_mapping(NOTE_PICKS[0][0], 6))
    controller = swarm_controller('tree_connectivity', d, DEFAULT.tree, DEFAULT.positions)
    assert sampled_spectral_radius(controller, DEFAULT.positions, DEFAULT.velocities,
                                   DEFAULT.masses, 0.005) > 1.0
    run = simulate(DEFAULT, controller, period=0.005, duration=2.0)
    assert not link_report(run.x, DEFAULT.tree, DEFAULT.radius)['connectivity_preserved']


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree_scenarios(min_n=3, max_n=9))
def test_auto_design_keeps_links_on_random_scenarios(data) -> None:
    s = parse_scenario(data)
    d = auto_design(s)
    assert d.feasible, d.failure  # the search must find a design on these scenarios
    check_all_conditions(s, d, None)
    controller = swarm_controller('tree_connectivity', d, s.tree, s.positions)
    # independent check: MuJoCo physics, the scenario's own profile
    run = simulate(s, controller, backend=MujocoBackend(s.masses, s.dim, s.timestep))
    assert link_report(run.x, s.tree, s.radius)['connectivity_preserved']


def test_infeasible_auto_design_names_the_stage() -> None:
    d = auto_design(DEFAULT, period=2.0)
    assert not d.feasible
    assert 'sampled at h = 2 s' in d.failure and d.failed_condition == 'sampled stability'


@pytest.mark.parametrize('dim', [2, 3])
def test_mujoco_backend_matches_point_masses(dim: int) -> None:
    masses = np.array([0.5, 1.5, 2.0])
    rng = np.random.default_rng(3)
    x0, v0 = rng.normal(size=(3, dim)), rng.normal(size=(3, dim))
    mj, pm = MujocoBackend(masses, dim, 0.0005), PointMassBackend(masses, dim, 0.0005)
    for backend in (mj, pm):
        backend.reset(x0, v0)
    lam1, lam2 = mj.inertia_bounds()
    np.testing.assert_allclose(lam1, masses)
    np.testing.assert_allclose(lam2, masses)
    for _ in range(50):
        forces = rng.normal(size=(3, dim))
        mj.step(forces, 0.02)
        pm.step(forces, 0.02)
    # semi-implicit Euler at 0.5 ms against the exact held-force solution
    np.testing.assert_allclose(mj.velocities, pm.velocities, atol=1e-9)
    np.testing.assert_allclose(mj.positions, pm.positions, atol=5e-3)
    assert mj.time == pytest.approx(1.0)


def test_backend_rejects_fractional_substeps() -> None:
    with pytest.raises(ValueError, match='not a whole number'):
        PointMassBackend(np.ones(2), 2, 0.0005).step(np.zeros((2, 2)), 0.0007)

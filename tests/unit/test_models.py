"""Slave models (``models/``): P.1-P.3 of each model against MuJoCo, and the scenario contract.

MuJoCo's ``mj_fullM`` and ``qfrc_bias`` are an independent computation of M(x) and
C(x, xdot) xdot from the bodies the model builds; the analytic model must agree with them at
random states, and its certified bounds must hold there.
"""

from __future__ import annotations

import copy

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core.errors import ScenarioError
from swarm_teleop_core.models import coriolis_force, coriolis_matrix, MODELS, PlanarArm, \
    PointMass
from swarm_teleop_core.models.planar_arm import certified_bounds, Link
from swarm_teleop_core.physics_mujoco import MujocoBackend
from swarm_teleop_core.scenario import parse_scenario

links = st.builds(Link, st.floats(0.2, 3.0), st.floats(0.1, 1.0), st.floats(0.0, 0.3))
arms = st.integers(2, 3).flatmap(lambda n: st.lists(links, min_size=n, max_size=n)).map(
    lambda ks: PlanarArm(tuple(ks)))
angles = st.floats(-10.0, 10.0)


def _state(arm: PlanarArm, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, arm.dof) * 3, rng.normal(size=arm.dof) * 3


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(arms, min_size=2, max_size=2).filter(lambda a: a[0].dof == a[1].dof),
       st.integers(0, 2 ** 31 - 1))
def test_mass_matrix_and_coriolis_match_mujoco_at_random_states(pair, seed) -> None:
    """P.1 data: M(x) equals mj_fullM's block; C(x, xdot) xdot equals qfrc_bias (no gravity)."""
    dim = pair[0].dof
    backend = MujocoBackend(np.full(2, np.nan), dim, 0.001, pair)
    rng = np.random.default_rng(seed)
    x, v = rng.uniform(-10, 10, (2, dim)), rng.normal(size=(2, dim)) * 5
    backend.reset(x, v)
    M = backend.mass_matrices()
    bias = backend.bias_forces()
    for i, arm in enumerate(pair):
        scale = float(np.max(np.abs(M[i])))
        assert np.allclose(arm.mass_matrix(x[i]), M[i], rtol=0, atol=1e-12 * scale)
        expected = coriolis_force(arm, x[i], v[i])
        assert np.allclose(expected, bias[i], rtol=0, atol=1e-12 * (1 + np.abs(bias[i]).max()))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arms, st.integers(0, 2 ** 31 - 1))
def test_p1_p2_p3_hold_at_random_states(arm, seed) -> None:
    """P.1: lambda_1 <= eig M(x) <= lambda_2; P.2: Mdot - 2C skew, Mdot checked against a
    central difference of M along xdot; P.3: |C(x, y) z| <= c |y| |z| for random y, z."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-10, 10, (64, arm.dof))
    y, z = rng.normal(size=(2, 64, arm.dof))
    lam1, lam2 = arm.inertia_bounds
    eig = np.linalg.eigvalsh(arm.mass_matrix(x))
    assert np.all(eig[:, 0] >= lam1) and np.all(eig[:, -1] <= lam2)
    skew = arm.mass_matrix_rate(x, y) - 2.0 * coriolis_matrix(arm, x, y)
    assert np.abs(skew + np.swapaxes(skew, -1, -2)).max() <= 1e-14 * (1 + lam2)
    step = 1e-6
    numeric = (arm.mass_matrix(x + step * y) - arm.mass_matrix(x - step * y)) / (2 * step)
    assert np.allclose(arm.mass_matrix_rate(x, y), numeric, atol=1e-7 * (1 + lam2))
    cz = np.einsum('...kj,...j->...k', coriolis_matrix(arm, x, y), z)
    bound = arm.coriolis_bound * np.linalg.norm(y, axis=1) * np.linalg.norm(z, axis=1)
    assert np.all(np.linalg.norm(cz, axis=1) <= bound)


@pytest.mark.parametrize('n', [2, 3])
def test_the_certified_bounds_are_close_to_the_true_extremes(n) -> None:
    """The sweep + Lipschitz margin is an outer bound, and not a loose one: a finer random
    search of the torus gets within the margin of it, and never outside it."""
    arm = PlanarArm(tuple(Link(1.0 - 0.2 * k, 0.5 - 0.1 * k, 0.05) for k in range(n)))
    bounds = certified_bounds(arm.links)
    rng = np.random.default_rng(0)
    q = np.c_[np.zeros(200_000), rng.uniform(-np.pi, np.pi, (200_000, n - 1))]
    eig = np.linalg.eigvalsh(arm.mass_matrix(q))
    gamma = np.sqrt(np.einsum('...kjm,...kjm->...', arm.christoffel(q), arm.christoffel(q)))
    lam1, lam2, c = bounds['lambda1'], bounds['lambda2'], bounds['c']
    assert lam1 <= eig[:, 0].min() <= lam1 * 1.6
    assert lam2 * 0.97 <= eig[:, -1].max() <= lam2
    assert c * 0.85 <= gamma.max() <= c


def test_two_link_bounds_by_hand() -> None:
    """The issue's arm: M_22 = I_2 + m_2 l_2^2 / 4 + a_2 = 0.10533, and with
    h = m_2 l_1 l_2 / 2 = 0.08 the only Christoffel symbols are -h sin q_2 (three) and
    +h sin q_2, so ||Gamma||_F <= 2 h = 0.16 (attained at q_2 = pi/2)."""
    arm = PlanarArm((Link(1.0, 0.5, 0.1), Link(0.8, 0.4, 0.1)))
    assert arm.mass_matrix(np.array([0.7, 0.3]))[1, 1] == pytest.approx(0.8 * 0.16 / 3 + 0.1)
    gamma = arm.christoffel(np.array([0.0, np.pi / 2]))
    assert gamma[0, 0, 1] == pytest.approx(-0.08) and gamma[1, 0, 0] == pytest.approx(0.08)
    assert 0.16 <= arm.coriolis_bound <= 0.16 * 1.01
    # M depends on q_2 only: eigenvalues at q_2 = 0 (stretched) and pi (folded) are extreme
    lam1, lam2 = arm.inertia_bounds
    assert lam2 == pytest.approx(np.linalg.eigvalsh(arm.mass_matrix(np.zeros(2)))[-1],
                                 rel=1e-3)


def test_point_mass_model_is_today_s_slave() -> None:
    m = PointMass(1.7)
    assert m.inertia_bounds == (1.7, 1.7) and m.coriolis_bound == 0.0
    assert np.array_equal(m.mass_matrix(np.zeros(3)), 1.7 * np.eye(3))
    assert not np.any(m.christoffel(np.ones((4, 2))))
    assert set(MODELS) >= {'point_mass', 'planar_arm'}


ARM_SCENARIO = {
    'dim': 2, 'radius': 0.6, 'epsilon': 0.2,
    'slaves': [
        {'model': 'planar_arm', 'position': [0.0, 0.3],
         'links': [{'mass': 1.0, 'length': 0.5, 'armature': 0.1},
                   {'mass': 0.8, 'length': 0.4, 'armature': 0.1}]},
        {'model': 'planar_arm', 'position': [0.1, 0.2],
         'links': [{'mass': 1.2, 'length': 0.4}, {'mass': 0.6, 'length': 0.3}]},
        {'mass': 1.0, 'position': [0.05, 0.25]}],
    'tree': [[1, 2], [1, 3]],
    'operator': {'f_bar': 0.5, 'profile': [{'until': 2.0, 'force': [0.5, 0.0]}]},
    'control': {'period': 0.01, 'design': 'auto'},
    'sim': {'duration': 4.0, 'timestep': 0.001}}


def test_the_scenario_contract_builds_one_model_per_slave() -> None:
    s = parse_scenario(ARM_SCENARIO)
    assert [m.name for m in s.slave_models] == ['planar_arm', 'planar_arm', 'point_mass']
    assert s.slave_models[1].links[0] == Link(1.2, 0.4, 0.0)  # armature defaults to 0
    assert np.isnan(s.masses[0]) and s.masses[2] == 1.0
    assert not s.point_masses_only
    plain = parse_scenario({**ARM_SCENARIO, 'slaves': [{'mass': 1.0, 'position': [0, 0]},
                                                       {'model': 'point_mass', 'mass': 2.0,
                                                        'position': [0.1, 0]},
                                                       {'mass': 1.0, 'position': [0, 0.1]}]})
    assert plain.models == () and plain.point_masses_only  # today's scenarios: unchanged


def test_every_problem_of_an_arm_entry_is_reported_at_once() -> None:
    data = copy.deepcopy(ARM_SCENARIO)
    data['slaves'][0]['links'] = data['slaves'][0]['links'][:1]
    data['slaves'][1]['links'][0]['mass'] = -1.0
    data['slaves'][1]['links'][1]['armature'] = -0.1
    data['slaves'][1]['links'][1]['colour'] = 'red'
    data['slaves'][1]['mass'] = 2.0
    data['slaves'][2]['model'] = 'quadrotor'
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, 'arms.yaml')
    text = str(info.value)
    for line in ('arms.yaml: slaves[1].links: a planar arm has one link per joint: expected 2 '
                 'links (dim: 2), got 1',
                 'slaves[2].mass: unknown key (allowed: model, position, velocity, links)',
                 'slaves[2].links[1].mass: must be positive, got -1',
                 'slaves[2].links[2].armature: must be non-negative, got -0.1',
                 'slaves[2].links[2].colour: unknown key (allowed: mass, length, armature)',
                 "slaves[3].model: unknown model 'quadrotor' (registered: point_mass, "
                 'planar_arm, unicycle)'):
        assert line in text
    assert '(6 problems)' in text
    with pytest.raises(ScenarioError, match=r'slaves\[1\]\.links: required key is missing'):
        parse_scenario({**ARM_SCENARIO, 'slaves': [{'model': 'planar_arm',
                                                    'position': [0, 0]}] +
                        ARM_SCENARIO['slaves'][1:]})


def test_the_model_knows_the_unit_of_its_coordinates() -> None:
    from swarm_teleop_core.models import coordinate_unit, PlanarArm, PointMass
    from swarm_teleop_core.models.planar_arm import Link
    arm = PlanarArm((Link(1.0, 0.5), Link(1.0, 0.5)))
    assert PointMass(1.0).unit == 'm' and arm.unit == 'rad'
    assert coordinate_unit([PointMass(1.0)] * 3) == 'm' and coordinate_unit([arm, arm]) == 'rad'
    assert coordinate_unit([PointMass(1.0), arm]) == 'm|rad' and coordinate_unit([]) == 'm'

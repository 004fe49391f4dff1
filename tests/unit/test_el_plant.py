"""The EL plant (``el_plant``): RK4 integration equal to MuJoCo's, the sampled-period
linearisation, and the world's runtime P.1 check."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_teleop_core.analysis import delayed_closed_loop, law_jacobians, zoh_closed_loop
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.el_plant import ELBackend, inertia_excursions, plant_for, \
    sampled_plant, world_backend
from swarm_teleop_core.models import PlanarArm
from swarm_teleop_core.models.planar_arm import Link
from swarm_teleop_core.physics import PointMassBackend
from swarm_teleop_core.physics_mujoco import MujocoBackend
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
ARMS = [PlanarArm((Link(1.0, 0.5, 0.1), Link(0.8, 0.4, 0.1))),
        PlanarArm((Link(0.5, 0.3), Link(2.0, 0.6)))]


def test_rk4_plant_steps_exactly_like_mujoco_rk4_on_hinge_chains() -> None:
    rng = np.random.default_rng(0)
    x, v = rng.uniform(-3, 3, (2, 2)), rng.normal(size=(2, 2))
    ours, theirs = ELBackend(ARMS, 2, 0.002), MujocoBackend(np.full(2, np.nan), 2, 0.002, ARMS)
    for plant in (ours, theirs):
        plant.reset(x, v)
    for k in range(50):
        forces = rng.normal(size=(2, 2))
        ours.step(forces, 0.01)
        theirs.step(forces, 0.01)
    assert np.allclose(ours.positions, theirs.positions, rtol=0, atol=1e-12)
    assert np.allclose(ours.velocities, theirs.velocities, rtol=0, atol=1e-11)
    assert ours.positions[0, 1] != x[0, 1]  # it moved


def test_sampled_plant_is_the_derivative_of_one_held_period() -> None:
    """A, B of ``sampled_plant`` (exact ZOH of the linearisation) against central differences
    of the RK4 plant over one period (d(M^-1 F)/dx is not zero: a nonzero F0 is used)."""
    rng = np.random.default_rng(1)
    x, v, F = rng.uniform(-2, 2, (2, 2)), rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    h = 0.01
    plant = sampled_plant(ARMS, x, v, F, h)

    def after(dx, dv, dF):
        backend = ELBackend(ARMS, 2, h / 50)
        backend.reset(x + dx, v + dv)
        backend.step(F + dF, h)
        return np.r_[backend.positions.ravel(), backend.velocities.ravel()]
    step = 1e-6
    numeric_A, numeric_B = np.zeros((8, 8)), np.zeros((8, 4))
    for col in range(8):
        e = np.zeros(8)
        e[col] = step
        numeric_A[:, col] = (after(e[:4].reshape(2, 2), e[4:].reshape(2, 2), 0)
                             - after(-e[:4].reshape(2, 2), -e[4:].reshape(2, 2), 0)) / (2 * step)
    for col in range(4):
        e = np.zeros(4)
        e[col] = step
        numeric_B[:, col] = (after(0, 0, e.reshape(2, 2))
                             - after(0, 0, -e.reshape(2, 2))) / (2 * step)
    assert np.allclose(plant.A, numeric_A, atol=1e-7)
    assert np.allclose(plant.B, numeric_B, atol=1e-9)
    assert np.abs(plant.A[4:, :4]).max() > 1e-3  # the x -> v coupling of a varying M


def test_for_point_masses_the_plant_is_today_s_exact_zoh_bit_for_bit() -> None:
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
    d = make_design(s)
    assert plant_for(s, d, s.period) is s.masses
    jx, jv = law_jacobians(s.positions, s.velocities, s.tree, d.gains())
    # the point-mass plant written as a SampledPlant gives the same transition matrices
    from swarm_teleop_core.el_plant import SampledPlant
    n, h = s.n_slaves * s.dim, s.period
    minv = np.diag(np.repeat(1.0 / s.masses, s.dim))
    A = np.block([[np.eye(n), h * np.eye(n)], [np.zeros((n, n)), np.eye(n)]])
    B = np.vstack([0.5 * h * h * minv, h * minv])
    general = SampledPlant(A, B)
    for relay, compute in ((0, 0), (2, 1)):
        exact = delayed_closed_loop(jx, jv, s.masses, s.dim, h, relay, compute)
        assert np.allclose(delayed_closed_loop(jx, jv, general, s.dim, h, relay, compute),
                           exact, rtol=1e-12, atol=1e-12)
    assert np.allclose(zoh_closed_loop(jx, jv, general, s.dim, h),
                       zoh_closed_loop(jx, jv, s.masses, s.dim, h), atol=1e-12)
    assert isinstance(world_backend('point_mass', s), PointMassBackend)


def test_the_offline_simulator_steps_the_arm_plant_like_the_mujoco_world() -> None:
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'arms_3link.yaml')
    d = make_design(s)
    controller = swarm_controller('tree_connectivity', d, s.tree, s.positions)
    ours = simulate(s, controller, duration=1.0)
    theirs = simulate(s, controller, duration=1.0, backend=world_backend('mujoco', s))
    assert np.allclose(ours.x[-1], theirs.x[-1], rtol=0, atol=1e-12)


def test_the_runtime_p1_check_reports_an_inertia_outside_the_model_bounds() -> None:
    backend = MujocoBackend(np.full(2, np.nan), 2, 0.002, ARMS)
    backend.reset(np.array([[0.0, 0.0], [0.0, np.pi]]), np.zeros((2, 2)))
    assert inertia_excursions(backend, ARMS) == []

    class Claims:  # a model claiming a tighter lambda_2 than the arm stretched out has
        def __init__(self, model, hi):
            self.inertia_bounds = (model.inertia_bounds[0], hi)
    stretched_max = float(np.linalg.eigvalsh(ARMS[0].mass_matrix(np.zeros(2)))[-1])
    out = inertia_excursions(backend, [Claims(ARMS[0], 0.9 * stretched_max), ARMS[1]])
    assert [i for i, _, _ in out] == [0]
    assert out[0][2] == pytest.approx(stretched_max)


def _three_link_at(period: float) -> dict:
    import yaml
    data = yaml.safe_load((ROOT / 'config' / 'scenarios' / 'arms_3link.yaml').read_text())
    data['control'] = {'period': period, 'design': {
        'rho': 0.05909, 'sigma': 0.05669, 'eta': 1.263, 'gamma': 0.8034, 'zeta': 2.862,
        'Gamma': 11.11, 'B': 6.039, 'q_fraction': 0.3}}
    return data


def test_an_arm_design_shortens_the_period_when_the_sampled_loop_needs_it() -> None:
    """This pick diverges sampled at 20 ms (spectral radius 1.9) and keeps every link at
    10 ms: the design says so and returns the 10 ms design (period.py)."""
    from swarm_teleop_core.period import shorter_periods
    from swarm_teleop_core.scenario import parse_scenario
    s = parse_scenario(_three_link_at(0.02))
    assert shorter_periods(0.02, s.timestep) == [0.01, 0.004, 0.002]  # whole physics steps
    d = make_design(s)
    assert d.feasible and d.period == 0.01
    assert d.search['period_shortened_from'] == 0.02
    assert d.validation['links_kept'] and d.validation['period'] == 0.01

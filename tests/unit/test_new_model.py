"""A new slave model is one class plus a registration (issue 27, item 3): the code outside
``models/`` asks the model (``is_point_mass``, ``certificate_dynamics``, ``base_reach``,
``stack_key``, ``speed_limit``, ``rebuilt_from_mass``, ``port``), never its class.

``DiagonalMass`` exists only here: a slave with a constant anisotropic inertia M = diag(m_k),
C = 0 (not the paper's point mass, which has M = m I). Registered at run time, it goes
through scenario loading, the offline plant, its linearisation, MuJoCo, the model checks, the
certificate and the proof without any edit outside ``models/``; and no ``isinstance`` (or
``type(...) is``) on a model class is left outside ``models/``.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm_teleop_core import certificate as cert, proof, safe_set
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.el_plant import default_backend, ELBackend, sampled_plant
from swarm_teleop_core.law import potential_energy, sliding_surface, swarm_theta
from swarm_teleop_core.limits import speed_limits
from swarm_teleop_core.models import all_point_masses, MODELS, ModelSpec
from swarm_teleop_core.physics_mujoco import MujocoBackend
from swarm_teleop_core.scenario import parse_scenario

from .design_checks import NOTE_PICKS

ROOT = Path(__file__).resolve().parents[2]
MODELS_DIR = ROOT / 'src' / 'swarm_teleop_core' / 'swarm_teleop_core' / 'models'
AXES = ('1 0 0', '0 1 0', '0 0 1')


@dataclass(frozen=True)
class DiagonalMass:
    """M = diag(masses), C = 0: a body on slide joints whose rotors add armature."""

    masses: tuple[float, ...]
    name: str = 'diagonal_mass'
    constant_inertia: bool = True
    port = 'task_space'
    unit = 'm'
    radius_allowance = 0.0
    is_point_mass = False
    rebuilt_from_mass = False
    base_reach = 0.0
    stack_key = None
    speed_limit = math.inf

    @property
    def dof(self) -> int:
        return len(self.masses)

    @property
    def certificate_dynamics(self) -> tuple[str, Any]:
        return ('diagonal_mass', self.masses)  # a kind the certificate does not know

    @property
    def inertia_bounds(self) -> tuple[float, float]:
        return (min(self.masses), max(self.masses))

    @property
    def coriolis_bound(self) -> float:
        return 0.0

    def law_position(self, position: np.ndarray) -> np.ndarray:
        return np.asarray(position, dtype=float)

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.diag(self.masses), x.shape[:-1] + (self.dof,) * 2).copy()

    def christoffel(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(x)[:-1] + (self.dof,) * 3)

    def mass_matrix_rate(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(x)[:-1] + (self.dof,) * 2)

    def joint_names(self, index: int) -> list[str]:
        return [f's{index}_{axis}' for axis in 'xyz'[:self.dof]]

    def mjcf_bodies(self, index: int, dim: int, base: np.ndarray) -> str:
        body = min(self.masses)
        joints = ''.join(
            f'<joint name="{name}" type="slide" axis="{AXES[a]}" damping="0" '
            f'armature="{self.masses[a] - body!r}" frictionloss="0" limited="false"/>'
            for a, name in enumerate(self.joint_names(index)))
        return (f'<body name="slave_{index}">{joints}<inertial pos="0 0 0" mass="{body!r}" '
                'diaginertia="0.001 0.001 0.001"/></body>')

    def stack(self, models: Any) -> Any:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        return {'model': self.name, 'masses': list(self.masses)}


def _parse(entry: dict[str, Any], dim: int, check: Any) -> DiagonalMass | None:
    masses = entry['masses']
    if not (isinstance(masses, list) and len(masses) == dim):
        check.add('masses', f'must be a list of {dim} masses')
        return None
    values = [check.positive(f'masses[{k + 1}]', m) for k, m in enumerate(masses)]
    return None if None in values else DiagonalMass(tuple(float(v) for v in values))


SCENARIO = {
    'dim': 2, 'radius': 0.6, 'epsilon': 0.2,
    'slaves': [{'model': 'diagonal_mass', 'masses': [1.0, 2.0], 'position': [0.0, 0.0]},
               {'mass': 1.5, 'position': [0.3, 0.0]},
               {'model': 'diagonal_mass', 'masses': [0.8, 1.2], 'position': [0.3, 0.3]}],
    'tree': [[1, 2], [2, 3]],
    'operator': {'f_bar': 0.5, 'profile': [{'until': 1.0, 'force': [0.5, 0.0]}]},
    'control': {'period': 0.01, 'design': 'auto'},
    'sim': {'duration': 1.0, 'timestep': 0.001}}


@pytest.fixture
def scenario(monkeypatch):
    monkeypatch.setitem(MODELS, 'diagonal_mass', ModelSpec({'masses': True}, _parse))
    return parse_scenario(SCENARIO, 'diagonal.yaml')


def _inverse_masses(scenario) -> np.ndarray:
    return np.array([1.0 / np.diag(m.mass_matrix(np.zeros(2))) for m in scenario.slave_models])


def test_a_registered_model_loads_and_drives_the_plants(scenario) -> None:
    names = [m.name for m in scenario.slave_models]
    assert names == ['diagonal_mass', 'point_mass', 'diagonal_mass']
    assert not scenario.point_masses_only and not all_point_masses(scenario.slave_models)
    assert np.isnan(scenario.masses[[0, 2]]).all() and scenario.masses[1] == 1.5
    assert scenario.unit == 'm' and np.isinf(speed_limits(scenario)).all()
    # the offline plant: RK4 of M xddot = F, exact for a constant acceleration
    h = scenario.period
    backend = default_backend(scenario, h)
    assert isinstance(backend, ELBackend)
    F = np.array([[0.5, -0.2], [0.1, 0.3], [-0.4, 0.6]])
    v0 = np.full((3, 2), 0.1)
    backend.reset(scenario.positions, v0)
    backend.step(F, h)
    a = F * _inverse_masses(scenario)
    np.testing.assert_allclose(backend.positions,
                               scenario.positions + v0 * h + 0.5 * a * h * h, atol=1e-12)
    np.testing.assert_allclose(backend.velocities, v0 + a * h, atol=1e-12)
    # its linearisation: B's force -> velocity block is h M^-1
    plant = sampled_plant(scenario.slave_models, scenario.positions, v0, F, h, steps=4)
    size = 6
    np.testing.assert_allclose(np.diag(plant.B[size:]), h * _inverse_masses(scenario).ravel(),
                               rtol=1e-6)
    # MuJoCo builds each slave's bodies from its model
    mujoco = MujocoBackend(scenario.masses, scenario.dim, scenario.timestep,
                           scenario.slave_models)
    mujoco.reset(scenario.positions, v0)
    np.testing.assert_allclose(mujoco.mass_matrices(),
                               [m.mass_matrix(np.zeros(2)) for m in scenario.slave_models],
                               atol=1e-12)


def test_the_certificate_asks_the_model_which_checks_apply(scenario) -> None:
    design = theorem1_design(scenario, HeuristicParameters.from_mapping(NOTE_PICKS[1][0], 3))
    models = scenario.slave_models
    # the general (not point-mass) paths, against the closed form with M = diag(m)
    rng = np.random.default_rng(3)
    x = scenario.positions + rng.uniform(-0.05, 0.05, (3, 2))
    v = rng.normal(size=(3, 2))
    th = swarm_theta(x, scenario.tree, design.P, design.Q, design.r)
    s = sliding_surface(v, th, design.sigma)
    kinetic = 0.5 * np.sum(np.sum(s * s / _inverse_masses(scenario), axis=1)
                           / cert.b_values(design))
    vp = potential_energy(scenario.tree.link_vectors(x), design.P, design.Q, design.r)
    assert cert.lyapunov(x, v, design, scenario.tree, models) == pytest.approx(kinetic + vp)
    # the model checks compare the model with MuJoCo; the proof has no M of its own for it
    checks = safe_set.model_checks(scenario, models, samples=4)
    assert checks['ok_model'] and checks['own_unchecked_slaves'] == [1, 3]
    report = proof.certify(scenario, design, samples=4, budget=2_000, search=4)
    by_name = {c['name']: c for c in report['conditions']}
    for name in ('P.1', 'P.3'):
        assert by_name[name]['status'] == 'sampled', by_name[name]
        assert 'slaves [1, 3]' in by_name[name]['method']
    assert report['verdict'] != 'CERTIFIED' and 'P.1' in report['failed']


def _model_classes() -> set[str]:
    names = set()
    for path in MODELS_DIR.glob('*.py'):
        names |= {node.name for node in ast.walk(ast.parse(path.read_text()))
                  if isinstance(node, ast.ClassDef)}
    return names


def _names_in(node: ast.AST) -> set[str]:
    return {n.id if isinstance(n, ast.Name) else n.attr for n in ast.walk(node)
            if isinstance(n, (ast.Name, ast.Attribute))}


def test_no_code_outside_models_tests_a_model_class() -> None:
    classes = _model_classes()
    assert {'PointMass', 'PlanarArm', 'Unicycle'} <= classes
    found = []
    for path in sorted((ROOT / 'src').rglob('*.py')):
        if MODELS_DIR in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            tested: set[str] = set()
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                    node.func.id in ('isinstance', 'issubclass') and len(node.args) == 2:
                tested = _names_in(node.args[1])
            elif isinstance(node, ast.Compare) and isinstance(node.left, ast.Call) and \
                    isinstance(node.left.func, ast.Name) and node.left.func.id == 'type':
                tested = set().union(*(_names_in(c) for c in node.comparators))
            if tested & classes:
                found.append(f'{path.relative_to(ROOT)}:{node.lineno}')
    assert not found, f'model classes tested outside models/: {found}'

"""Scenario loading: the shipped files load, and every kind of bad input is named clearly."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from swarm_teleop_core.errors import ScenarioError
from swarm_teleop_core.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / 'config' / 'scenarios' / 'default.yaml'


@pytest.fixture
def raw() -> dict:
    return yaml.safe_load(DEFAULT.read_text())


def test_default_scenario_loads_as_specified() -> None:
    s = load_scenario(DEFAULT)
    assert s.n_slaves == 6 and s.dim == 2
    np.testing.assert_allclose(s.masses, [1.0, 1.2, 0.8, 1.5, 1.0, 1.1])
    assert s.tree.edges == ((0, 1), (0, 2), (1, 3), (1, 4), (2, 5))
    assert s.radius == 1.0 and s.epsilon == 0.28 and s.f_bar == 5.0
    np.testing.assert_allclose(s.operator_force(5.0), [5.0, 0.0])
    np.testing.assert_allclose(s.operator_force(10.0), [0.0, 0.0])
    np.testing.assert_allclose(s.operator_force(99.0), [0.0, 0.0])
    np.testing.assert_allclose(s.velocities, 0.0)


@pytest.mark.parametrize('path', sorted((ROOT / 'config' / 'scenarios').glob('*.yaml')))
def test_every_shipped_scenario_is_valid(path: Path) -> None:
    assert load_scenario(path).n_slaves >= 2


def _mutated(raw: dict, edit) -> dict:
    data = copy.deepcopy(raw)
    edit(data)
    return data


def _set(path: list, value):
    def edit(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


BAD_INPUTS = [
    (_set(['bogus'], 1), r'bogus: unknown key'),
    (_set(['slaves', 0, 'colour'], 'red'), r'slaves\[1\]\.colour: unknown key'),
    (_set(['dim'], 4), r'dim: must be 2 or 3'),
    (_set(['dim'], 2.5), r'dim: must be an integer'),
    (_set(['radius'], 'one'), r'radius: must be a number, got str'),
    (_set(['radius'], float('nan')), r'radius: must be finite'),
    (_set(['radius'], -1.0), r'radius: must be positive'),
    (_set(['epsilon'], 0.0), r'epsilon: must be positive'),
    (_set(['epsilon'], 1.5), r'epsilon: must be smaller than radius'),
    (_set(['slaves', 1, 'mass'], 0.0), r'slaves\[2\]\.mass: must be positive'),
    (_set(['slaves', 1, 'mass'], True), r'slaves\[2\]\.mass: must be a number'),
    (_set(['slaves', 2, 'position'], [0.0, 0.0, 0.0]),
     r'slaves\[3\]\.position: expected 2 numbers \(dim: 2\), got 3'),
    (_set(['slaves', 2, 'position'], [0.0, float('inf')]),
     r'slaves\[3\]\.position\.y: must be finite'),
    (_set(['slaves', 2, 'velocity'], [0.0]), r'slaves\[3\]\.velocity: expected 2 numbers'),
    (_set(['tree'], [[1, 2], [1, 3], [2, 4], [2, 5], [4, 5]]), r'tree: edge 4-5 closes a cycle'),
    (_set(['tree'], [[1, 2], [1, 3], [2, 4], [2, 5]]), r'tree: 4 edges leave the 6 slaves in 2'),
    (_set(['tree'], [[1, 2], [1, 3], [2, 4], [2, 5], [3, 3]]), r'tree: edge 3-3 is a self-loop'),
    (_set(['tree'], [[1, 2], [1, 3], [2, 4], [2, 5], [2, 1]]), r'tree: edge 2-1 is listed twice'),
    (_set(['tree'], [[1, 2], [1, 3], [2, 4], [2, 5], [3, 7]]),
     r'tree\[5\]: unknown slave id 7 \(ids are 1..6\)'),
    (_set(['tree'], [[1, 2], [1, 3], [2, 4], [2, 5], [3, 'six']]), r'tree\[5\]\[2\]: must be an'),
    (_set(['slaves', 1, 'position'], [0.72, 0.0]),
     r'tree: initial link 1-2 has length 0.72, which is not strictly shorter than radius - '
     r'epsilon = 0.72 \(Assumption 1\)'),
    (_set(['operator', 'f_bar'], 0), r'operator\.f_bar: must be positive'),
    (_set(['operator', 'profile'], [{'until': 1.0, 'force': [6.0, 0.0]}]),
     r'operator\.profile\[1\]\.force: \|f\| = 6 exceeds f_bar = 5 \(Assumption 2\)'),
    (_set(['operator', 'profile'], [{'until': 2.0, 'force': [1.0, 0.0]},
                                    {'until': 1.0, 'force': [0.0, 0.0]}]),
     r'operator\.profile\[2\]\.until: must be later'),
    (_set(['operator', 'profile'], []), r'operator\.profile: must be a non-empty list'),
    (_set(['control', 'period'], 0.0), r'control\.period: must be positive'),
    (_set(['control', 'design'], 'magic'), r'control\.design: must be "auto" or a mapping'),
    (_set(['control', 'design'], {'rho': 1.0}), r'control\.design\.sigma: required key'),
    (_set(['control', 'design'], {'rho': 1, 'sigma': 1, 'eta': [1, 1], 'gamma': 1, 'zeta': 1,
                                  'Gamma': 1, 'B': 1}),
     r'control\.design\.eta: expected a scalar or 6 values'),
    (_set(['control', 'design'], {'rho': 1, 'sigma': 1, 'eta': 1, 'gamma': 1, 'zeta': 1,
                                  'Gamma': 1, 'B': -1}), r'control\.design\.B: must be positive'),
    (_set(['sim', 'timestep'], 0.03), r'sim\.timestep: 0.03 s is longer than the control'),
    (_set(['sim', 'timestep'], 0.0003), r'sim\.timestep: the control period 0.02 s must be a'),
    (_set(['sim'], None), r'sim: must be a mapping, got NoneType'),
]


@pytest.mark.parametrize('edit, message', BAD_INPUTS)
def test_bad_input_names_field_and_reason(raw: dict, edit, message: str) -> None:
    with pytest.raises(ScenarioError, match=r'^bad\.yaml: ' + message):
        parse_scenario(_mutated(raw, edit), 'bad.yaml')


def test_missing_required_key(raw: dict) -> None:
    del raw['radius']
    with pytest.raises(ScenarioError, match=r'radius: required key is missing'):
        parse_scenario(raw, 'x.yaml')


def test_invalid_yaml_names_line(tmp_path: Path) -> None:
    bad = tmp_path / 'broken.yaml'
    bad.write_text('dim: 2\nslaves: [\n')
    with pytest.raises(ScenarioError, match=r'broken\.yaml: invalid YAML at line \d+'):
        load_scenario(bad)


def test_missing_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r'nope\.yaml: cannot read file'):
        load_scenario(tmp_path / 'nope.yaml')


def test_top_level_must_be_mapping() -> None:
    with pytest.raises(ScenarioError, match=r'x\.yaml: the top level must be a mapping, got list'):
        parse_scenario([1, 2], 'x.yaml')


def test_every_problem_is_listed_at_once_with_1_based_slave_ids(raw: dict) -> None:
    """Six mistakes, one run: each is named with its field; slaves[k] is slave k."""
    data = copy.deepcopy(raw)
    data['slaves'][0]['mass'] = -1.0
    data['slaves'][3]['position'] = [0.0, 'x']
    data['operator']['f_bar'] = 0
    data['control']['period'] = -0.02
    data['sim']['timestep'] = 'fast'
    data['bogus'] = 1
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, 'many.yaml')
    text = str(info.value)
    for expected in ('bogus: unknown key', 'slaves[1].mass: must be positive',
                     'slaves[4].position.y: must be a number', 'operator.f_bar: must be positive',
                     'control.period: must be positive', 'sim.timestep: must be a number',
                     '(6 problems)'):
        assert expected in text, (expected, text)
    assert all(line.lstrip().startswith('many.yaml: ') for line in text.splitlines()[:-1])
    assert len(info.value.more) == 5


def _problems(raw: dict) -> str:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(raw, 'bad.yaml')
    return str(caught.value)


def test_independent_tree_problems_are_all_reported_at_once(raw: dict) -> None:
    # a cycle among 1-2-3 and slave 6 left out: both, not only the first
    raw['tree'] = [[1, 2], [1, 3], [2, 3], [2, 4], [2, 5]]
    text = _problems(raw)
    assert 'edge 2-3 closes a cycle' in text and 'not connected to slave 1: 6' in text
    # a self-loop and a forest
    raw['tree'] = [[1, 2], [1, 3], [4, 4], [2, 5], [3, 6]]
    text = _problems(raw)
    assert 'edge 4-4 is a self-loop' in text and 'not connected to slave 1: 4' in text
    # a duplicate edge and a too-long initial link
    raw['tree'] = [[1, 2], [1, 2], [1, 3], [2, 4], [2, 5], [3, 6], [1, 6]]
    text = _problems(raw)
    assert 'edge 1-2 is listed twice' in text and 'initial link 1-6 has length' in text
    # malformed pairs, each named
    raw['tree'] = [[1, 2], [1], [2, 'x'], [9, 3]]
    text = _problems(raw)
    assert 'tree[2]: must be a pair' in text and 'tree[3][2]: must be an integer' in text
    assert 'tree[4]: unknown slave id 9' in text


def test_an_explicit_designs_missing_and_unknown_keys_come_in_one_report(raw: dict) -> None:
    raw['control']['design'] = {'rho': 0.1, 'sigma': 0.1, 'Gama': 10.0}
    text = _problems(raw)
    for key in ('eta', 'gamma', 'zeta', 'Gamma', 'B'):
        assert f'control.design.{key}: required key is missing' in text
    assert 'control.design.Gama: unknown key' in text


def test_an_empty_file_is_called_empty(tmp_path) -> None:
    empty = tmp_path / 'empty.yaml'
    empty.write_text('# nothing yet\n')
    with pytest.raises(ScenarioError, match=r'empty\.yaml: the file is empty'):
        load_scenario(empty)

"""Designed once (the design cache), a design refused for another scenario, the frozen
design, the anytime search (budget, progress, workers), driven sessions, the arms' plant."""

from __future__ import annotations

import dataclasses
import io
import json
import os
from pathlib import Path
import pickle
import subprocess
import sys

import numpy as np
import pytest

from swarm_teleop_core import autodesign
from swarm_teleop_core.anytime import Budget, SearchProgress, Workers
from swarm_teleop_core.autodesign import design_for, driven_scenario, make_design
from swarm_teleop_core.design import Design, HeuristicParameters, theorem1_design
from swarm_teleop_core.design_cache import cache_dir, check_design_matches, design_key, \
    request_of, scenario_content, scenario_signature
from swarm_teleop_core.errors import ScenarioError
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .design_checks import NOTE_PICKS

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
BASELINE = load_scenario(ROOT / 'config' / 'scenarios' / 'baseline_push.yaml')  # explicit
PATH3 = {
    'name': 'path3', 'dim': 2, 'radius': 1.0, 'epsilon': 0.2,
    'slaves': [{'mass': 1.0, 'position': [0.0, 0.0]}, {'mass': 1.5, 'position': [0.5, 0.0]},
               {'mass': 0.8, 'position': [1.0, 0.1]}],
    'tree': [[1, 2], [2, 3]],
    'operator': {'f_bar': 2.0, 'profile': [{'until': 4.0, 'force': [2.0, 0.0]},
                                           {'until': 8.0, 'force': [0.0, 0.0]}]},
    'control': {'period': 0.02, 'design': 'auto'},
    'sim': {'duration': 8.0, 'timestep': 0.001}}


@pytest.fixture
def cache_home(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'cache'))
    return tmp_path / 'cache'


def _counting(monkeypatch) -> list[str]:
    """make_design replaced by a counting wrapper (how often the cache designs)."""
    calls: list[str] = []
    real = autodesign.make_design

    def counted(scenario, *args, **kwargs):
        calls.append(scenario.name)
        return real(scenario, *args, **kwargs)
    monkeypatch.setattr(autodesign, 'make_design', counted)
    return calls


def test_a_second_request_designs_nothing(cache_home, monkeypatch) -> None:
    calls = _counting(monkeypatch)
    first, where = design_for(BASELINE)
    assert calls == ['baseline_push'] and where.startswith('designed, cached in ')
    again, where = design_for(BASELINE)
    assert calls == ['baseline_push'], 'the second request designed again'
    assert where.startswith(f'cache {cache_home / "swarm_teleop" / "designs"}')
    assert again.to_dict() == json.loads(json.dumps(first.to_dict()))
    files = list((cache_home / 'swarm_teleop' / 'designs').glob('*.json'))
    assert len(files) == 1
    assert not list(Path(BASELINE.source).parent.glob('*.json')), 'never next to the scenario'


def test_an_edited_scenario_or_other_options_design_again(cache_home, monkeypatch) -> None:
    calls = _counting(monkeypatch)
    design_for(BASELINE)
    design_for(dataclasses.replace(BASELINE, name='renamed'))  # the name is not content
    assert len(calls) == 1
    design_for(BASELINE.with_period(BASELINE.period / 2))
    design_for(BASELINE, budget=30.0)
    assert len(calls) == 3
    base = request_of(0, None, None, 60.0, False)
    keys = {design_key(BASELINE, base),
            design_key(dataclasses.replace(BASELINE, radius=BASELINE.radius * 1.1), base),
            design_key(BASELINE, request_of(1, None, None, 60.0, False)),
            design_key(BASELINE, request_of(0, None, None, 60.0, True)),
            design_key(BASELINE, request_of(0, None, autodesign.AutoOptions(seed=1), 60.0,
                                            False))}
    assert len(keys) == 5


def test_no_cache_designs_and_stores_nothing(cache_home, monkeypatch) -> None:
    calls = _counting(monkeypatch)
    _, where = design_for(BASELINE, use_cache=False)
    _, where = design_for(BASELINE, use_cache=False)
    assert len(calls) == 2 and 'not cached' in where
    assert not (cache_home / 'swarm_teleop').exists()


def test_the_cache_follows_xdg_cache_home(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'x'))
    assert cache_dir() == tmp_path / 'x' / 'swarm_teleop' / 'designs'
    monkeypatch.setenv('XDG_CACHE_HOME', 'relative/path')  # not absolute: ignored (XDG)
    monkeypatch.setenv('HOME', str(tmp_path / 'home'))
    assert cache_dir() == tmp_path / 'home' / '.cache' / 'swarm_teleop' / 'designs'


CONCURRENT = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
from swarm_teleop_core import autodesign
from swarm_teleop_core.scenario import load_scenario
real = autodesign.make_design
def slow(scenario, *args, **kwargs):
    with open(sys.argv[3], 'a') as log:
        log.write('designed\n')
    time.sleep(1.0)
    return real(scenario, *args, **kwargs)
autodesign.make_design = slow
design, where = autodesign.design_for(load_scenario(sys.argv[2]))
print(where.split()[0])
'''


def test_concurrent_processes_design_once(cache_home, tmp_path) -> None:
    """Three processes ask for the same design at once (as the slaves of a run started by
    hand do): one designs, the others wait on the lock and read its file."""
    log = tmp_path / 'designed.log'
    env = {**os.environ, 'XDG_CACHE_HOME': str(cache_home)}
    procs = [subprocess.Popen([sys.executable, '-c', CONCURRENT,
                               str(ROOT / 'src' / 'swarm_teleop_core'), BASELINE.source,
                               str(log)], stdout=subprocess.PIPE, text=True, env=env)
             for _ in range(3)]
    outs = [p.communicate(timeout=300)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert log.read_text().splitlines() == ['designed']
    assert sorted(out[-1] for out in outs) == ['cache', 'cache', 'designed,']


def _explicit(scenario) -> Design:
    pick = NOTE_PICKS[2][0]
    return theorem1_design(scenario, HeuristicParameters.from_mapping(pick, scenario.n_slaves))


def test_a_design_for_another_scenario_is_refused() -> None:
    design = _explicit(DEFAULT).replace(made_for=scenario_signature(DEFAULT))
    check_design_matches(design, DEFAULT, 'design.json')  # its own scenario: accepted
    data = DEFAULT.raw
    other_radius = parse_scenario({**data, 'radius': 1.2, 'epsilon': 0.28})
    with pytest.raises(ScenarioError, match=r'design\.json: r: design is for r = 1, the '
                       r'scenario .* has 1\.2'):
        check_design_matches(design, other_radius, 'design.json')
    other_eps = parse_scenario({**data, 'epsilon': 0.25})
    with pytest.raises(ScenarioError, match=r'design\.json: epsilon: design is for epsilon'):
        check_design_matches(design, other_eps, 'design.json')
    wide = parse_scenario({**data, 'radius': 2.0})  # room for another spanning tree
    wide_design = _explicit(wide).replace(made_for=scenario_signature(wide))
    other_tree = parse_scenario({**data, 'radius': 2.0,
                                 'tree': [[1, 2], [1, 3], [2, 4], [4, 5], [3, 6]]})
    check_design_matches(wide_design, wide, 'design.json')
    with pytest.raises(ScenarioError, match=r'design\.json: scenario\.tree: design is for '
                       r'the tree \[1-2, 1-3, 2-4, 2-5, 3-6\], the scenario .* has '
                       r'\[1-2, 1-3, 2-4, 4-5, 3-6\]'):
        check_design_matches(wide_design, other_tree, 'design.json')
    slaves = [dict(s) for s in data['slaves']]
    slaves[2] = dict(slaves[2], mass=slaves[2]['mass'] * 2)
    other_mass = parse_scenario({**data, 'slaves': slaves})
    with pytest.raises(ScenarioError, match=r'design\.json: scenario\.masses: design is for '
                       r'the masses'):
        check_design_matches(design, other_mass, 'design.json')
    fewer = parse_scenario({**data, 'slaves': data['slaves'][:5], 'tree': [
        e for e in data['tree'] if max(e) <= 5]})
    with pytest.raises(ScenarioError, match=r'design is for 6 slaves'):
        check_design_matches(design, fewer, 'design.json')


def test_a_design_file_without_its_scenario_is_still_checked() -> None:
    """Design files written before ``made_for``: radius, epsilon, slaves and inertia bounds."""
    design = _explicit(DEFAULT)
    assert design.made_for is None
    slaves = [dict(s) for s in DEFAULT.raw['slaves']]
    slaves[0] = dict(slaves[0], mass=3.0)
    with pytest.raises(ScenarioError, match=r'lambda1: design is for inertia bounds'):
        check_design_matches(design, parse_scenario({**DEFAULT.raw, 'slaves': slaves}), 'f')


def test_the_design_is_frozen() -> None:
    design = _explicit(DEFAULT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        design.P = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError, match='frozen'):
        design.conditions['(23)'] = {}
    with pytest.raises(TypeError, match='frozen'):
        design.conditions['(23)']['ok'] = False
    with pytest.raises(ValueError, match='read-only'):
        design.K0[0] = 0.0
    changed = design.replace(period=0.01)
    assert changed.period == 0.01 and design.period is None
    assert changed.gains() is changed.gains()  # one immutable value, made once
    back = pickle.loads(pickle.dumps(design))
    assert back.to_dict() == design.to_dict()
    assert Design.from_dict(json.loads(json.dumps(design.to_dict()))).to_dict() == \
        json.loads(json.dumps(design.to_dict()))


def test_progress_says_what_the_search_found() -> None:
    out = io.StringIO()
    progress = SearchProgress(out, after=0.0, every=0.0)
    progress.update(stage='sampling', tried=32, feasible=20)
    progress.update(stage='confirming', best=0.42)
    progress.done('feasible, follow speed 0.42 m/s')
    lines = out.getvalue().splitlines()
    assert 'sampling: 32 candidates tried, 20 feasible, best follow speed none confirmed' \
        in lines[0]
    assert 'confirming: 32 candidates tried, 20 feasible, best follow speed 0.42 m/s' in lines[1]
    assert lines[-1].endswith('feasible, follow speed 0.42 m/s')
    silent = io.StringIO()
    quiet = SearchProgress(silent, after=3600.0)
    quiet.update(tried=5)
    quiet.done('x')
    assert silent.getvalue() == ''


def test_the_design_does_not_depend_on_the_number_of_workers() -> None:
    s = parse_scenario(PATH3)
    one = make_design(s, workers=1)
    two = make_design(s, workers=2)
    assert one.feasible and two.feasible
    assert one.search['budget']['workers'] == 1
    for key in ('rho', 'sigma', 'Gamma', 'P', 'Q'):
        assert getattr(one, key) == getattr(two, key)
    np.testing.assert_array_equal(one.K0, two.K0)
    assert one.following['follow_speed'] == two.following['follow_speed']


def test_workers_degrade_to_one_process() -> None:
    with Workers(1) as workers:
        assert workers.parallel == 1
        assert workers.map(pow, [(2, 3), (3, 2)]) == [8, 9]
        assert workers.submit(pow, 2, 5).result() == 32


def test_a_short_budget_still_returns_a_confirmed_design() -> None:
    """Out of budget after the samples: the search does not optimise, confirms the best
    candidates it has until one is confirmed, and says the budget ran out."""
    d = make_design(DEFAULT, budget=0.5)
    assert d.search['budget']['exhausted'] and d.search['budget']['seconds'] == 0.5
    assert d.search['nelder_mead_starts'] == 0 and d.search['confirmed'] == 1
    assert d.feasible and d.validation['links_kept']
    assert d.following['follow_speed'] > 0
    with pytest.raises(ValueError, match='budget'):
        Budget(0.0)


def test_a_driven_design_ignores_the_profile_and_duration(cache_home) -> None:
    short, long = DEFAULT.with_duration(15.0), DEFAULT.with_duration(60.0)
    reprofiled = parse_scenario({**DEFAULT.raw, 'operator': {
        'f_bar': DEFAULT.f_bar, 'profile': [{'until': 2.0, 'force': [0.0, 3.0]}]}})
    contents = [json.dumps(scenario_content(driven_scenario(s)), sort_keys=True)
                for s in (short, long, reprofiled)]
    assert contents[0] == contents[1] == contents[2]
    assert autodesign.default_settle_time(driven_scenario(short)) == \
        autodesign.DRIVEN_SETTLE_TIME
    first, where = design_for(short, driven=True)
    assert where.startswith('designed')
    again, where = design_for(long, driven=True)
    assert where.startswith('cache'), 'the same driven design is not taken from the cache'
    assert first.following['follow_speed'] == again.following['follow_speed'] > 0
    assert first.search['driven_session']['settle_time'] == autodesign.DRIVEN_SETTLE_TIME


def test_a_driven_run_prints_its_follow_speed_at_start(cache_home, capsys) -> None:
    from swarm_bringup.run_files import prepare_design
    design = prepare_design(DEFAULT.with_duration(15.0), force=False, driven=True)
    out = capsys.readouterr().out
    speed = design.following['follow_speed']
    assert f'design: follow speed {speed:.3g} m/s at f_bar (designed for a driven session' \
        in out


def test_stacked_arms_match_the_christoffel_form() -> None:
    """The closed-form arm plant (ArmStack, PlanarArm.acceleration) against M^-1 (F - C xdot)
    from the Christoffel symbols, for 2 and 3 joints and different arms."""
    from swarm_teleop_core.models.base import coriolis_force
    from swarm_teleop_core.models.planar_arm import ArmStack, Link, PlanarArm
    rng = np.random.default_rng(3)
    for n, count in ((2, 4), (3, 2)):  # (each new arm sweeps its bounds: few 3-link ones)
        arms = [PlanarArm(tuple(Link(float(rng.uniform(0.3, 1.2)), float(rng.uniform(0.2, 0.6)),
                                     float(rng.uniform(0.0, 0.1))) for _ in range(n)))
                for _ in range(count)]
        x, v, f = (rng.normal(size=(4, n)) for _ in range(3))
        arms = (arms * 4)[:4]
        want = np.array([np.linalg.solve(a.mass_matrix(x[i]), f[i] - coriolis_force(a, x[i],
                                                                                    v[i]))
                         for i, a in enumerate(arms)])
        np.testing.assert_allclose(ArmStack(arms).acceleration(x, v, f), want, atol=1e-12)
        np.testing.assert_allclose(arms[0].acceleration(x, v, f[:1].repeat(4, 0)),
                                   [np.linalg.solve(arms[0].mass_matrix(x[i]),
                                                    f[0] - coriolis_force(arms[0], x[i], v[i]))
                                    for i in range(4)], atol=1e-12)

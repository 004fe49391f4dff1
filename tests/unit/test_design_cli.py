"""The installed ``design`` executable: JSON output, exit codes, no tracebacks."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DESIGN = ROOT / 'install' / 'swarm_teleop_core' / 'lib' / 'swarm_teleop_core' / 'design'
DEFAULT = ROOT / 'config' / 'scenarios' / 'default.yaml'
BASELINE = ROOT / 'config' / 'scenarios' / 'baseline_push.yaml'
UNICYCLES = ROOT / 'config' / 'scenarios' / 'unicycles.yaml'


def _run(*args: str) -> subprocess.CompletedProcess:
    # a safety net, not a timing assertion: a design on a loaded machine can take minutes
    return subprocess.run([str(DESIGN), *args], capture_output=True, text=True, timeout=900,
                          env=os.environ.copy())


def test_default_json_is_feasible_and_validated() -> None:
    out = _run(str(DEFAULT), '--json')
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in ('feasible', 'period', 'rho', 'sigma', 'Gamma', 'P', 'Q', 'lambda_L', 'psi_max',
                'Vp0', 'Delta', 'B', 'D', 'eta', 'gamma', 'zeta', 'lambda2', 'c'):
        assert key in data, key
    assert data['feasible'] is True and data['period'] == pytest.approx(0.02)
    assert len(data['B']) == 6 and data['Vp0'] + data['Delta'] < data['psi_max']


def test_readable_output_and_period_option() -> None:
    out = _run(str(DEFAULT), '--period', '0.05')
    assert out.returncode == 0, out.stderr
    assert 'FEASIBLE' in out.stdout and 'validated for period: 0.05' in out.stdout


def test_bad_scenario_exits_2_without_traceback(tmp_path: Path) -> None:
    data = yaml.safe_load(DEFAULT.read_text())
    data['slaves'][0]['mass'] = -1
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(data))
    out = _run(str(bad), '--json')
    assert out.returncode == 2
    assert 'Traceback' not in out.stderr
    assert 'bad.yaml: slaves[1].mass: must be positive' in out.stderr


def test_infeasible_design_exits_2_with_condition(tmp_path: Path) -> None:
    data = yaml.safe_load(DEFAULT.read_text())
    data['control']['design'] = {'rho': 0.03, 'sigma': 1, 'eta': 0.3, 'gamma': 0.3,
                                 'zeta': 0.3, 'Gamma': 1000, 'B': 30, 'Q': 0.09, 'P': 0.001}
    path = tmp_path / 'infeasible.yaml'
    path.write_text(yaml.safe_dump(data))
    out = _run(str(path), '--json')
    assert out.returncode == 2
    assert json.loads(out.stdout)['feasible'] is False
    assert 'condition (23)' in out.stderr and 'Traceback' not in out.stderr


def test_missing_file_exits_2() -> None:
    out = _run('/nonexistent/scenario.yaml')
    assert out.returncode == 2 and 'cannot read file' in out.stderr


def test_relay_delay_is_designed_for_and_reported(tmp_path: Path) -> None:
    out = _run(str(DEFAULT), '--relay-delay', '3', '--json')
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data['relay_delay_steps'] == 3 and data['compute_delay_steps'] == 0
    assert data['validation']['relay_delay_steps'] == 3 and data['validation']['links_kept']
    assert data['gain_form'] == 'corrected'
    realtime = json.loads(_run(str(DEFAULT), '--realtime', '--json').stdout)
    assert realtime['compute_delay_steps'] == 0  # the measured latency is under a period
    assert realtime['late_fraction_covered'] == 0.2 and realtime['late_burst_covered'] == 1.0
    assert realtime['validation']['lateness']['links_kept']


def test_an_unmet_relay_delay_exits_2_with_the_longest_delay_met(tmp_path: Path) -> None:
    data = yaml.safe_load(DEFAULT.read_text())
    data['control'] = {'period': 0.002, 'design': {
        'rho': 0.02, 'sigma': 0.01, 'eta': 10, 'gamma': 10, 'zeta': 10, 'Gamma': 100, 'B': 100,
        'q_fraction': 0.6}}
    data['sim'] = {'duration': 3.0, 'timestep': 0.0005}
    data['operator']['profile'] = [{'until': 2.0, 'force': [5.0, 0.0]}]
    path = tmp_path / 'stiff.yaml'
    path.write_text(yaml.safe_dump(data))
    out = _run(str(path), '--relay-delay', '6')
    assert out.returncode == 2 and 'Traceback' not in out.stderr
    assert 'relays 6 periods late' in out.stderr
    assert 'the longest relay delay met is 1 period' in out.stderr
    negative = _run(str(path), '--relay-delay', '-1')
    assert negative.returncode == 2 and 'must be a non-negative integer' in negative.stderr


@pytest.mark.parametrize('scenario', [DEFAULT, BASELINE], ids=['default', 'baseline_push'])
def test_json_k0_and_d_follow_the_corrected_22(scenario: Path) -> None:
    """K_i(0) = sigma sum_j Lambda_ij + Gamma_i / b_1 + rho lambda_i2 / 2 + K_margin (Gamma / b_1,
    the erratum) and D_k meets the corrected Dbar_k >= 0, recomputed here from the JSON."""
    from swarm_teleop_core.law import mismatch_gain
    from swarm_teleop_core.scenario import load_scenario
    out = _run(str(scenario), '--json')
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    s = load_scenario(scenario)
    sigma, b = d['sigma'], [B + d['sigma'] * D for B, D in zip(d['B'], d['D'])]
    for i in range(s.n_slaves):
        nb = list(s.tree.neighbours[i])
        lam = float(mismatch_gain(s.positions[i] - s.positions[nb], d['lambda2'][i], d['c'][i],
                                  d['eta'][i], d['gamma'][i], d['zeta'][i], d['P'], d['Q'],
                                  s.radius).sum())
        gamma_term = d['Gamma'] / b[0] if i == 0 else 0.0
        expected = sigma * lam + gamma_term + 0.5 * d['rho'] * d['lambda2'][i] + \
            d['K_margin'][i]
        assert d['K0'][i] == pytest.approx(expected, rel=1e-12)
        own = 2 * sigma * len(nb) * (d['eta'][i] + d['gamma'][i] + d['zeta'][i])
        charged = sum(2 * sigma * (d['eta'][j] + d['gamma'][j]) / b[j] for j in nb)
        assert d['D'][i] - own - b[i] * charged >= -1e-9 * d['D'][i]


def test_an_installed_scenario_is_found_by_name_from_any_directory(tmp_path: Path) -> None:
    done = subprocess.run([str(DESIGN), 'default.yaml', '--json'], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)['feasible']


def test_a_second_run_designs_nothing_and_budget_is_checked(tmp_path: Path) -> None:
    """The second `design` of the same scenario reads the design cache (never next to the
    scenario), prints the same design, and says where it came from."""
    env = {**os.environ, 'XDG_CACHE_HOME': str(tmp_path / 'cache')}

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(DESIGN), *args], capture_output=True, text=True,
                              timeout=300, env=env)
    first, second = run(str(BASELINE)), run(str(BASELINE))
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    cache = tmp_path / 'cache' / 'swarm_teleop' / 'designs'
    assert 'design: designed, cached in ' + str(cache) in first.stderr
    assert 'design: cache ' + str(cache) in second.stderr
    assert second.stdout == first.stdout
    assert len(list(cache.glob('*.json'))) == 1
    bad = run(str(BASELINE), '--budget', '0')
    assert bad.returncode == 2 and '--budget: must be a positive number' in bad.stderr
    assert 'Traceback' not in bad.stderr


def test_an_input_delay_is_designed_for_as_the_robot_plants_do() -> None:
    """``--input-delay 3.5``: the fractional delay of an emulated run, validated with the
    realtime lateness; a negative one is refused with exit 2."""
    out = _run(str(UNICYCLES), '--input-delay', '3.5', '--json')
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data['compute_delay_steps'] == 3.5
    assert data['validation']['compute_delay_steps'] == 3.5
    assert data['validation']['lateness']['links_kept']
    bad = _run(str(UNICYCLES), '--input-delay', '-1')
    assert bad.returncode == 2 and 'must be a non-negative number of periods' in bad.stderr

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


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(DESIGN), *args], capture_output=True, text=True, timeout=120,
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
    assert 'bad.yaml: slaves[0].mass: must be positive' in out.stderr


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

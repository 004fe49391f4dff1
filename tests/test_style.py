"""flake8 (ament style, 99 columns) over the whole tree."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def test_flake8_clean() -> None:
    out = subprocess.run([sys.executable, '-m', 'flake8', '--max-line-length', '99',
                          'src', 'tests', 'bench'], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_core_never_imports_rclpy() -> None:
    core = ROOT / 'src' / 'swarm_teleop_core' / 'swarm_teleop_core'
    offenders = [p.name for p in core.rglob('*.py')
                 if 'import rclpy' in p.read_text() or 'from rclpy' in p.read_text()]
    assert offenders == []

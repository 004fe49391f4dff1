"""mypy over the pure core (swarm_teleop_core): any error fails, as in ``make lint``."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
CORE = Path('src') / 'swarm_teleop_core' / 'swarm_teleop_core'


def test_core_is_mypy_clean() -> None:
    out = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', 'mypy.ini', str(CORE)],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'Success: no issues found' in out.stdout

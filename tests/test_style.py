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


def test_package_xml_declares_every_ros_import() -> None:
    """What a package imports from ROS (or from this workspace) is an exec_depend of it."""
    import re
    workspace = {p.name for p in (ROOT / 'src').iterdir() if (p / 'package.xml').exists()}
    missing = []
    for pkg in sorted(workspace):
        xml = (ROOT / 'src' / pkg / 'package.xml').read_text()
        deps = set(re.findall(r'<exec_depend>([^<]+)</exec_depend>', xml))
        for source in (ROOT / 'src' / pkg / pkg).rglob('*.py'):
            for name in re.findall(r'^(?:from|import) ([a-z_0-9]+)', source.read_text(), re.M):
                is_ros = name == 'rclpy' or name.endswith(('_msgs', '_interfaces')) or \
                    name in workspace
                if is_ros and name != pkg and name not in deps:
                    missing.append(f'{pkg}: {name}')
    assert sorted(set(missing)) == []

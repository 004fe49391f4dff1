"""config/ is installed with swarm_bringup, so nodes and the runner find a scenario by name
from any directory (as `ros2 run ... -p scenario_file:=default.yaml` would)."""

from __future__ import annotations

import os
import subprocess

from swarm_bringup.processes import executable, ros_environment
from swarm_ros_common import installed_config

from .harness import fresh_domain_id, ROOT


def test_a_scenario_name_resolves_to_the_installed_copy(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for name in ('default.yaml', 'config/scenarios/default.yaml'):
        found = installed_config(name)
        assert found.endswith('share/swarm_bringup/config/scenarios/default.yaml'), found
        assert open(found).read() == (ROOT / 'config' / 'scenarios' / 'default.yaml').read_text()
    assert installed_config('slave.yaml', 'params') == installed_config(
        'config/params/slave.yaml')
    assert installed_config('nope.yaml') == 'nope.yaml'  # left for the loader to report


def test_the_runner_takes_a_scenario_name_from_another_directory(tmp_path) -> None:
    domain = fresh_domain_id()
    done = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), 'default.yaml', '--out', 'out',
         '--no-plots', '--duration', '0.5', '--domain-id', str(domain)],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
        env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / 'out' / 'metrics.json').exists()

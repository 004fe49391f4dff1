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


def test_every_process_gets_the_installed_fast_dds_profile(monkeypatch) -> None:
    """A writer heartbeat of 250 ms (Fast DDS's default is 3 s): a sample lost in a full
    shared-memory port is repaired within a quarter second, not seconds later."""
    import xml.etree.ElementTree as ElementTree
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    path = ros_environment(1, dict(os.environ))['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert path.endswith('share/swarm_bringup/config/dds/fastdds_profiles.xml'), path
    assert open(path).read() == (ROOT / 'config' / 'dds' / 'fastdds_profiles.xml').read_text()
    ns = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    writer = ElementTree.parse(path).getroot().find('d:profiles/d:data_writer', ns)
    assert writer.get('is_default_profile') == 'true'
    period = writer.find('d:times/d:heartbeatPeriod', ns)
    assert int(period.find('d:sec', ns).text) + int(period.find('d:nanosec', ns).text) / 1e9 \
        == 0.25
    # a profile of the user's own is kept
    mine = {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/my_profiles.xml'}
    assert ros_environment(1, mine)['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/etc/my_profiles.xml'

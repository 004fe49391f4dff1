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


def _tree_copy(tmp_path) -> 'os.PathLike':
    """A copy of the repository's working tree (its config/ and src/), as a clone has it."""
    import shutil
    copy = tmp_path / 'clone'
    shutil.copytree(ROOT / 'config', copy / 'config')
    shutil.copytree(ROOT / 'src', copy / 'src',
                    ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
    return copy


def test_in_a_working_tree_a_scenario_name_reads_the_trees_file_edited_or_new(tmp_path):
    """A researcher edits a shipped scenario and adds one; ``design NAME.yaml`` from the
    repository's root reads each (and says which file), with a warning that the installed
    copy of the edited one differs; from elsewhere the installed copy is read."""
    tree = _tree_copy(tmp_path)
    shipped = tree / 'config' / 'scenarios' / 'baseline_push.yaml'
    text = shipped.read_text()
    assert '\nname: ' in text
    edited = '\n'.join('name: edited_push' if line.startswith('name: ') else line
                       for line in text.splitlines()) + '\n'
    shipped.write_text(edited)
    (tree / 'config' / 'scenarios' / 'mine.yaml').write_text(
        edited.replace('name: edited_push', 'name: my_new_push'))
    design = str(executable('swarm_teleop_core', 'design'))
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}

    def run(name: str, cwd) -> subprocess.CompletedProcess:
        done = subprocess.run([design, name], capture_output=True, text=True, timeout=300,
                              cwd=cwd, env=env)
        assert done.returncode == 0, done.stderr[-2000:]
        return done
    done = run('baseline_push.yaml', tree)
    assert f'scenario edited_push ({shipped})' in done.stdout, done.stdout[:400]
    assert f'reading {shipped} (this working tree); the installed copy' in done.stderr
    assert 'differs' in done.stderr
    done = run('mine.yaml', tree)
    mine = tree / 'config' / 'scenarios' / 'mine.yaml'
    assert f'scenario my_new_push ({mine})' in done.stdout and 'warning' not in done.stderr
    done = run('baseline_push.yaml', tree / 'docs' if (tree / 'docs').is_dir() else tree / 'src')
    assert f'scenario edited_push ({shipped})' in done.stdout  # from a subdirectory too
    outside = tmp_path / 'elsewhere'
    outside.mkdir()
    done = run('baseline_push.yaml', outside)
    assert 'share/swarm_bringup/config/scenarios/baseline_push.yaml' in done.stdout
    assert 'edited_push' not in done.stdout and 'warning' not in done.stderr


def test_an_unchanged_tree_file_is_read_without_a_warning(tmp_path) -> None:
    from swarm_teleop_core.scenario import resolve_config
    tree = _tree_copy(tmp_path)
    found, warning = resolve_config('default.yaml', start=tree)
    assert found == str(tree / 'config' / 'scenarios' / 'default.yaml') and warning is None
    found, warning = resolve_config('slave.yaml', 'params', start=tree / 'src')
    assert found == str(tree / 'config' / 'params' / 'slave.yaml') and warning is None
    assert resolve_config('nope.yaml', start=tree) == ('nope.yaml', None)

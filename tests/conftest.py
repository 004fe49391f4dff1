"""Test session set-up: the workspace's packages importable and its executables runnable.

Mirrors ``source install/setup.bash`` for the child processes the tests start, so plain
``pytest`` works too, and keeps every ROS process on this host (ROS_AUTOMATIC_DISCOVERY_RANGE)
in a domain of the run's own (ROS_DOMAIN_ID, chosen from the pid when unset).
"""

from __future__ import annotations

import os
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('swarm_teleop_core', 'swarm_ros_common', 'world_sim_node', 'swarm_slave_node',
            'master_bridge_node', 'swarm_bringup', 'robot_bridge', 'robot_emulator')

for package in PACKAGES:
    path = str(ROOT / 'src' / package)
    if path not in sys.path:
        sys.path.insert(0, path)


def _prepend(variable: str, entries: list[str]) -> None:
    current = [p for p in os.environ.get(variable, '').split(os.pathsep) if p]
    os.environ[variable] = os.pathsep.join([e for e in entries if e not in current] + current)


_install = ROOT / 'install'
_prepend('AMENT_PREFIX_PATH', [str(_install / p) for p in PACKAGES if (_install / p).is_dir()])
_prepend('PYTHONPATH', [str(site) for p in PACKAGES
                        for site in (_install / p / 'lib').glob('python3*/site-packages')])
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(20 + os.getpid() % 60))
# the Fast DDS profile the runner gives its processes (a 250 ms writer heartbeat), for the
# tests' own probe participants too
# the design cache ($XDG_CACHE_HOME/swarm_teleop/designs) of this test run only: never the
# user's, and shared by the run's processes (a design is made once per test run)
import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
_cache_home = tempfile.mkdtemp(prefix='swarm_test_cache_')
os.environ['XDG_CACHE_HOME'] = _cache_home
atexit.register(shutil.rmtree, _cache_home, True)
_profiles = ROOT / 'config' / 'dds' / 'fastdds_profiles.xml'
if _profiles.is_file():
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(_profiles))


def pytest_collection_modifyitems(config, items) -> None:
    """Tests under tests/integration and tests/faults start real processes: marked
    ``integration``, so ``make test-fast`` (``-m 'not integration'``) leaves them out."""
    import pytest
    for item in items:
        parts = Path(str(item.fspath)).relative_to(ROOT).parts
        if parts[:2] in (('tests', 'integration'), ('tests', 'faults')):
            item.add_marker(pytest.mark.integration)


import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def own_latency_cache(tmp_path_factory, monkeypatch):
    """Each test its own latency cache (swarm_bringup.latency_cache): a run's design never
    depends on what another test's run measured under the machine's load."""
    monkeypatch.setenv('SWARM_TELEOP_LATENCY_CACHE', str(tmp_path_factory.mktemp('latency')))

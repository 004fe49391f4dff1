"""The Fast DDS discovery server (``--discovery server``): across emulated hosts whose network
forwards no multicast it alone carries discovery, and it is one more supervised process.

The hosts tests need root and iproute2 (network namespaces); the single-host one does not.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import shutil
import signal
import subprocess

import pytest

from tests.integration.harness import fresh_domain_id, wait_for_progress
from tests.integration.test_hosts import finish, killed_on_failure, leftovers, runner

HOSTS = pytest.mark.skipif(os.geteuid() != 0 or shutil.which('ip') is None,
                           reason='needs root and iproute2 (network namespaces)')


def server_processes(port: int) -> list[int]:
    """Pids of running discovery servers listening on ``port`` (from /proc)."""
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if argv and argv[0].endswith(b'fast-discovery-server') and str(port).encode() in argv:
            pids.append(int(entry.name))
    return pids


@HOSTS
def test_without_multicast_only_the_server_carries_discovery_and_the_run_equals_one_hosts(
        tmp_path: Path):
    """Three hosts on a bridge that forwards no multicast: with simple discovery nothing on
    host 0 ever hears of a slave, and the run ends at --startup-timeout saying so; with the
    server every link is kept and the lockstep run is bit for bit the single host's."""
    domain = fresh_domain_id()
    one, simple, server = tmp_path / 'one', tmp_path / 'simple', tmp_path / 'server'
    proc = runner(one, domain, '--duration', '3')
    stdout, stderr = finish(proc)
    assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]

    proc = runner(simple, domain, '--duration', '3', '--hosts', '3', '--no-multicast',
                  '--startup-timeout', '30')
    stdout, stderr = finish(proc)
    assert proc.returncode == 1, stdout[-2000:] + stderr[-3000:]
    assert 'discovery incomplete after 30 s: nothing from slaves 1-8 (on hosts 1, 2)' in stderr
    assert 'this network forwards none (--no-multicast); --discovery server carries it' \
        in stderr and 'Traceback' not in stderr
    failed = json.loads((simple / 'metrics.json').read_text())
    assert not failed['complete'] and failed.get('samples', 0) == 0
    assert [e['event'] for e in failed['events']] == ['startup_timeout']
    assert failed['events'][0]['slaves'] == list(range(1, 9))
    assert 'first_step_s' not in failed['startup']
    assert leftovers(domain) == []

    proc = runner(server, domain, '--duration', '3', '--hosts', '3', '--no-multicast',
                  '--discovery', 'server')
    stdout, stderr = finish(proc)
    assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]
    single = json.loads((one / 'metrics.json').read_text())
    across = json.loads((server / 'metrics.json').read_text())
    assert across['connectivity_preserved'] and across['missed_steps'] == 0
    assert across['final_positions'] == single['final_positions']  # bit for bit (JSON repr)
    assert across['samples'] == single['samples'] == 151
    address = f'10.231.{domain}.1:{11811 + domain}'
    assert across['startup']['discovery'] == 'server' and across['startup']['server'] == address
    assert 0 < across['startup']['publishers_seen_s'] <= across['startup']['first_step_s']
    hosts = across['hosts']
    assert 'discovery_server' in hosts['0']['nodes']
    for k in ('1', '2'):  # the slave hosts' discovery went through their links
        assert across['startup']['traffic'][k]['tx_packets'] > 0
        assert hosts[k]['rx_bytes'] > 4 * across['samples'] * 700
    log = (server / 'logs' / 'discovery_server.log').read_text()
    assert f'UDPv4:[10.231.{domain}.1]:{11811 + domain}' in log
    assert server_processes(11811 + domain) == []  # gone after the run
    assert leftovers(domain) == []


PROBE = """
import sys, time, rclpy
rclpy.init()
node = rclpy.create_node('by_hand_probe')
deadline = time.monotonic() + float(sys.argv[1])
names = set()
while time.monotonic() < deadline and '/world/status' not in names:
    rclpy.spin_once(node, timeout_sec=0.1)
    names |= {name for name, _types in node.get_topic_names_and_types()}
print(len(names), '/world/status' in names, round(time.monotonic() - deadline, 1))
"""


def by_hand_probe(domain: int, port: int, seconds: float, super_client: bool
                  ) -> tuple[int, bool, float]:
    """A node started by hand as docs/deploying.md says: (topics it saw, whether it saw
    /world/status, seconds before its deadline it did)."""
    import sys
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE':
           'LOCALHOST', 'ROS_DISCOVERY_SERVER': f'127.0.0.1:{port}'}
    env.pop('ROS_SUPER_CLIENT', None)
    if super_client:
        env['ROS_SUPER_CLIENT'] = 'TRUE'
    done = subprocess.run([sys.executable, '-c', PROBE, str(seconds)], capture_output=True,
                          text=True, env=env, timeout=seconds + 60)
    assert done.returncode == 0, done.stderr[-2000:]
    count, seen, left = done.stdout.split()[-3:]
    return int(count), seen == 'True', -float(left)


def test_the_servers_death_is_reported_and_ends_the_run(tmp_path: Path):
    """On this machine alone (no root needed): the server listens on loopback; a node started
    by hand with ROS_DISCOVERY_SERVER joins the run, and sees the run's topics only as a
    super client; when the server dies the run ends with exit 1 naming it, nothing is left
    running."""
    domain = fresh_domain_id()
    port = 11811 + domain
    proc = runner(tmp_path, domain, '--duration', '60', '--discovery', 'server')
    with killed_on_failure(proc):
        wait_for_progress(tmp_path, 0.5, proc)  # discovered, matched and stepping
        count, seen, left = by_hand_probe(domain, port, 60.0, super_client=True)
        assert seen and count > 30  # every slave's topics
        # a plain client hears only of its own topics, however long it waits (its deadline
        # is what the super client needed, twice, and at least 5 s)
        count, seen, _left = by_hand_probe(domain, port, max(5.0, 2 * (60.0 - left)),
                                           super_client=False)
        assert not seen and count < 5
        pids = server_processes(port)
        assert len(pids) == 1
        cmdline = Path(f'/proc/{pids[0]}/cmdline').read_bytes().split(b'\0')
        assert cmdline[cmdline.index(b'-l') + 1] == b'127.0.0.1'
        os.kill(pids[0], signal.SIGKILL)
    stdout, stderr = finish(proc)
    assert proc.returncode == 1, stdout[-2000:] + stderr[-3000:]
    assert 'node discovery_server died (exit code -9)' in stderr
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert [e['node'] for e in m['events'] if e['event'] == 'node_died'] == \
        ['discovery_server']
    assert m['startup']['server'] == f'127.0.0.1:{port}'
    assert server_processes(port) == []
    assert subprocess.run(['pgrep', '-f', f'{tmp_path}/scenario.yaml'],
                          capture_output=True).returncode == 1  # no node left running

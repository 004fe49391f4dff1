"""The swarm across emulated hosts (network namespaces on a private bridge; needs root).

Host 0 runs the world, the master bridge and the recorder; hosts 1 and 2 run slaves 1-4 and
5-8 of a tree whose links 2-5, 3-6 and 4-7 cross between them.
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from pathlib import Path
import re
import shutil
import signal
import subprocess
import time

import pytest
from swarm_bringup.hosts import HostNetwork
from swarm_bringup.processes import executable, ros_environment
from swarm_bringup.rundata import load_recorded_run

from tests.integration.harness import fresh_domain_id, wait_for_progress

pytestmark = pytest.mark.skipif(os.geteuid() != 0 or shutil.which('ip') is None,
                                reason='needs root and iproute2 (network namespaces)')

SCENARIO = Path(__file__).resolve().parents[2] / 'config' / 'scenarios' / 'eight_hosts.yaml'


def quickly_settling(directory: Path, duration: float) -> Path:
    """eight_hosts with an explicit design that comes to rest soon after the push (the
    fixed-sample ranking's pick): slaves cut off for seconds drift at their last velocity,
    and the test of a host coming back needs them still in range when it does. (``design:
    auto`` follows faster and settles over a quarter of the time left after the push.)"""
    import yaml
    from swarm_teleop_core.autodesign import AutoOptions, make_design
    from swarm_teleop_core.scenario import load_scenario
    d = make_design(load_scenario(SCENARIO).with_duration(duration),
                    options=AutoOptions(strategy='ranking'))
    raw = yaml.safe_load(SCENARIO.read_text())
    raw['control']['design'] = {'rho': d.rho, 'sigma': d.sigma, 'eta': d.eta.tolist(),
                                'gamma': d.gamma.tolist(), 'zeta': d.zeta.tolist(),
                                'Gamma': d.Gamma, 'B': d.B.tolist(), 'Q': d.Q, 'P': d.P}
    path = directory / 'eight_hosts_settling.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def runner(out: Path, domain: int, *extra: str, scenario: Path = SCENARIO) -> subprocess.Popen:
    args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
            '--domain-id', str(domain), '--no-plots', *extra]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ros_environment(domain, dict(os.environ)))


def finish(proc: subprocess.Popen, timeout: float = 300) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()


@contextmanager
def killed_on_failure(proc: subprocess.Popen):
    """The runner is killed if the block fails (the test's own steps, not the run)."""
    try:
        yield
    except BaseException:
        proc.kill()
        raise


def leftovers(domain: int) -> list[str]:
    """Namespaces of that run still there, and any interface of ours in this namespace."""
    names = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    ours = [line.split()[0] for line in names.splitlines()
            if line.startswith(f'swarm{domain}-')]
    links = subprocess.run(['ip', '-o', 'link'], capture_output=True, text=True).stdout
    return ours + [line for line in links.splitlines() if re.search(r': (h\d+|br0)[@:]', line)]


def set_link(domain: int, host: int, state: str) -> None:
    subprocess.run(['ip', '-n', f'swarm{domain}-net', 'link', 'set', f'h{host}', state],
                   check=True)


def wait_for_line(proc: subprocess.Popen, pattern: str, timeout: float = 120) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f'runner ended before {pattern!r}: {proc.stderr.read()}')
        if re.search(pattern, line):
            return line
    raise AssertionError(f'no {pattern!r} within {timeout} s')


def test_a_lockstep_run_across_three_hosts_is_bit_identical_to_one_host(tmp_path: Path):
    """The run across hosts is also in a swarm namespace, which changes nothing either."""
    domain = fresh_domain_id()
    one, three = tmp_path / 'one', tmp_path / 'three'
    for out, extra in ((one, ()), (three, ('--hosts', '3', '--namespace', '/fleet_h'))):
        proc = runner(out, domain, *extra)
        stdout, stderr = finish(proc)
        assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]
    single = json.loads((one / 'metrics.json').read_text())
    across = json.loads((three / 'metrics.json').read_text())
    assert across['connectivity_preserved'] and across['missed_steps'] == 0
    assert across['final_positions'] == single['final_positions']  # bit for bit (JSON repr)
    assert across['samples'] == single['samples'] == 501
    assert 'hosts' not in single
    assert (single['namespace'], across['namespace']) == ('/', '/fleet_h')
    hosts = across['hosts']
    assert hosts['0']['nodes'] == ['world_sim', 'master_bridge', 'experiment (recorder)',
                                   'safety_watchdog']
    assert (hosts['1']['slaves'], hosts['2']['slaves']) == ([1, 2, 3, 4], [5, 6, 7, 8])
    assert hosts['1']['namespace'] == f'swarm{domain}-h1'
    assert hosts['2']['address'] == f'10.231.{domain}.3'
    steps = across['samples']
    for k in ('1', '2'):
        # each slave host received 4 states (an Odometry is over 700 bytes of CDR) and sent
        # 4 forces every step over its own interface: the traffic really crossed the links
        assert hosts[k]['rx_bytes'] > 4 * steps * 700
        assert hosts[k]['tx_bytes'] > 4 * steps * 100
        assert hosts[k]['tx_packets'] > 4 * steps
        assert 0 < hosts[k]['latency_median_ms'] <= hosts[k]['latency_p99_ms']
    assert hosts['0']['tx_bytes'] > hosts['1']['rx_bytes']  # the world sends every state
    assert leftovers(domain) == []


def test_a_slave_host_that_goes_down_is_dropped_and_rejoins_when_it_is_back(tmp_path: Path):
    domain = fresh_domain_id()
    # 60 s of sim time: at today's speed the time left after the cable is back must still
    # give DDS a few wall seconds to deliver the host's data again
    scenario = quickly_settling(tmp_path, 60.0)
    proc = runner(tmp_path, domain, '--hosts', '3', '--tolerate-slave-death',
                  '--duration', '60', scenario=scenario)
    with killed_on_failure(proc):
        wait_for_progress(tmp_path, 10.0, proc)  # let go at 4 s: nearly at rest by now
        set_link(domain, 2, 'down')
        line = wait_for_line(proc, r'absent 4')  # the world gave up on slaves 5-8
        absent_at = float(re.match(r'^t = +([0-9.]+) /', line).group(1))
        wait_for_progress(tmp_path, absent_at + 1.0, proc)  # > hold_time: they are lost
        set_link(domain, 2, 'up')
    stdout, stderr = finish(proc)
    assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]
    assert 'host 2 (10.231.' in stderr and 'continuing without slaves 5-8' in stderr
    assert 'is reachable again' in stderr
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert m['complete'] and m['sim_time'] == 60.0
    events = [(e['event'], e['host'], e['slaves']) for e in m['events']]
    assert events == [('host_down', 2, [5, 6, 7, 8]), ('host_up', 2, [5, 6, 7, 8])]
    down, up = (e['sim_time'] for e in m['events'])
    # the world stopped waiting for them and stopped relaying their poses, then relayed again
    world = (tmp_path / 'logs' / 'world_sim.log').read_text()
    for i in (5, 6, 7, 8):
        assert f'slave_{i}: silent for 5 steps' in world
        assert f'slave_{i} is publishing again' in world
    # their neighbours across the link held them, then lost them, then had them back
    for reporter, neighbour in (('slave_2', 'slave_5'), ('slave_3', 'slave_6'),
                                ('slave_4', 'slave_7')):
        said = [e for e in m['neighbour_reports']
                if (e['reporter'], e['neighbour']) == (reporter, neighbour)]
        assert [e['status'] for e in said] == ['lost', 'back'], said
        assert down <= said[0]['held_since'] < said[0]['sim_time'] < down + 2.0
        assert up - 0.5 <= said[1]['sim_time'] < 60.0  # back once the cable is
    # nothing recorded is lost: the bag alone gives back every step
    _scenario, _design, data = load_recorded_run(tmp_path / 'run.mcap')
    assert len(data.series()['t']) == m['samples'] > 1000
    assert leftovers(domain) == []


def test_without_tolerance_a_host_going_down_ends_the_run_with_the_event(tmp_path: Path):
    domain = fresh_domain_id()
    proc = runner(tmp_path, domain, '--hosts', '3')
    with killed_on_failure(proc):
        wait_for_progress(tmp_path, 1.0, proc)
        set_link(domain, 1, 'down')
    stdout, stderr = finish(proc)
    assert proc.returncode == 1, stdout[-2000:] + stderr[-3000:]
    assert 'host 1 (10.231.' in stderr and 'slaves 1-4 unreachable' in stderr
    assert 'Traceback' not in stderr
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert not m['complete'] and 'host 1' in m['end_reason']
    assert [e['event'] for e in m['events']] == ['host_down']
    _scenario, _design, data = load_recorded_run(tmp_path / 'run.mcap')
    assert len(data.series()['t']) == m['samples'] > 50
    assert leftovers(domain) == []


def test_ctrl_c_and_a_killed_runner_leave_no_network_behind(tmp_path: Path):
    domain = fresh_domain_id()
    proc = runner(tmp_path / 'a', domain, '--hosts', '3')
    with killed_on_failure(proc):
        wait_for_progress(tmp_path / 'a', 0.5, proc)
        assert len(leftovers(domain)) == 4  # three hosts and the switch, while it runs
        proc.send_signal(signal.SIGINT)
    finish(proc)
    assert proc.returncode == 130 and leftovers(domain) == []
    # a runner killed outright cannot clean up; the next run with that domain id does
    stale = HostNetwork(domain, 3)
    stale.create()
    assert len(leftovers(domain)) == 4
    proc = runner(tmp_path / 'b', domain, '--hosts', '3', '--duration', '1')
    stdout, stderr = finish(proc)
    assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]
    assert leftovers(domain) == []

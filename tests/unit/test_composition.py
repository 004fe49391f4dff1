"""How slaves are grouped into processes, and the runner's defaults for it."""

from __future__ import annotations

import subprocess
from types import SimpleNamespace

from hypothesis import given, strategies as st
import pytest

from swarm_bringup import processes
from swarm_bringup.experiment import default_slaves_per_process, start_nodes
from swarm_bringup.processes import check_realtime_priority, slave_chunks, \
    slave_process_name, slaves_in
from swarm_slave_node.slave_group import parse_slave_ids
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.scenario import load_scenario

from tests.integration.harness import DEFAULT_SCENARIO


@given(st.integers(1, 200), st.integers(1, 64))
def test_chunks_cover_every_slave_once_with_at_most_k_each(n, k):
    chunks = slave_chunks(n, k)
    ids = [i for first, last in chunks for i in range(first, last + 1)]
    assert ids == list(range(1, n + 1))
    sizes = [last - first + 1 for first, last in chunks]
    assert max(sizes) <= k and max(sizes) - min(sizes) <= 1  # as even as possible
    assert len(chunks) == -(-n // k)


@given(st.integers(1, 200), st.integers(1, 200))
def test_process_names_say_which_slaves_they_run(first, size):
    last = first + size - 1
    name = slave_process_name(list(range(first, last + 1)))
    assert slaves_in(name) == list(range(first, last + 1))
    assert name == (f'slave_{first}' if size == 1 else f'slaves_{first}-{last}')


def test_other_processes_run_no_slave():
    assert slaves_in('world_sim') == slaves_in('master_bridge') == slaves_in('slave_x') == []


def test_the_default_is_one_slave_process_per_core():
    assert default_slaves_per_process(6, 2) == 3
    assert default_slaves_per_process(48, 2) == 24
    assert default_slaves_per_process(5, 2) == 3
    assert default_slaves_per_process(1, 8) == 1


def test_slave_ids_accept_lists_and_ranges():
    assert parse_slave_ids('1-3,7') == [1, 2, 3, 7]
    assert parse_slave_ids('4') == [4]
    assert parse_slave_ids('2-3,3-4') == [2, 3, 4]


@pytest.mark.parametrize('text, reason', [
    ('', 'is not an id'), ('a-b', 'is not an id'), ('3-1', 'empty range'),
    ('0-2', '1-based'), ('1,,2', 'is not an id')])
def test_bad_slave_ids_are_refused_with_a_reason(text, reason):
    with pytest.raises(SwarmTeleopError, match=reason):
        parse_slave_ids(text)


class RecordingGroup:
    """Stands in for the runner's ProcessGroup: keeps what would be started."""

    def __init__(self):
        self.started = []
        self.prefixes = {}

    def start(self, name, package, exe, params, arguments=(), host=0, prefix=()):
        self.started.append((name, exe, params, arguments))
        self.prefixes[name] = prefix


def started_by_runner(tmp_path, **changes) -> RecordingGroup:
    """What ``start_nodes`` starts for the default scenario, with the runner's defaults
    changed as given."""
    scenario = load_scenario(DEFAULT_SCENARIO)
    args = SimpleNamespace(**{
        'executor': 'events', 'relay_drop': 0.0, 'relay_delay': None, 'fault_seed': 0,
        'mode': 'lockstep', 'monitor_every': 1, 'on_overload': 'slow',
        'controller': 'tree_connectivity', 'live': None, 'slaves_per_process': 3,
        'rt_priority': 0, **changes})
    group = RecordingGroup()
    start_nodes(group, DEFAULT_SCENARIO, tmp_path / 'design.json', scenario,
                SimpleNamespace(compute_delay_steps=0, covered_lateness_steps=0), args, 2.0,
                {0: list(range(1, scenario.n_slaves + 1))})
    return group


@pytest.mark.parametrize('per_process', [1, 3])
def test_the_runner_subscribes_no_slave_to_the_clock(tmp_path, per_process):
    """A slave's time is its own state's stamp: only the bridge (its force profile is a
    function of sim time) runs on /clock, so a /clock write has 2 readers, not N + 2."""
    group = started_by_runner(tmp_path, slaves_per_process=per_process)
    on_sim_time = {name for name, _, params, _ in group.started if params.get('use_sim_time')}
    slaves = [name for name, exe, _, _ in group.started if exe in ('slave', 'slave_group')]
    assert on_sim_time == {'master_bridge'}
    assert len(slaves) == -(-load_scenario(DEFAULT_SCENARIO).n_slaves // per_process)


@pytest.mark.parametrize('priority', [0, 50])
def test_rt_priority_puts_the_control_loop_under_sched_fifo(tmp_path, priority):
    """World, slaves and bridge under ``chrt --fifo P``; nothing else (the recorder runs in
    the runner itself), and no prefix at all without the option."""
    group = started_by_runner(tmp_path, mode='realtime', rt_priority=priority)
    expected = ('chrt', '--fifo', '50') if priority else ()
    assert set(group.prefixes) == {'world_sim', 'slaves_1-3', 'slaves_4-6', 'master_bridge'}
    assert all(prefix == expected for prefix in group.prefixes.values())


@pytest.mark.parametrize('priority, reason', [(-1, 'must be 0'), (100, 'in 1..99')])
def test_rt_priority_out_of_range_is_refused(priority, reason):
    with pytest.raises(SwarmTeleopError, match=reason):
        check_realtime_priority(priority)


def test_rt_priority_not_permitted_is_refused_with_chrts_reason(monkeypatch):
    refused = subprocess.CompletedProcess([], 1, '', "chrt: failed to set pid 0's policy: "
                                          'Operation not permitted')
    monkeypatch.setattr(processes.subprocess, 'run', lambda *a, **k: refused)
    monkeypatch.setattr(processes.shutil, 'which', lambda name: '/usr/bin/chrt')
    with pytest.raises(SwarmTeleopError, match='SCHED_FIFO is not permitted here .*Operation '
                       'not permitted.*ulimit -r'):
        check_realtime_priority(50)

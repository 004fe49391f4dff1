"""The launch plan: which processes a run starts, with which parameters and slaves, checked
without starting any."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from swarm_bringup import processes
from swarm_bringup.launch_plan import launch_plan, LaunchPlan, RECORDER
from swarm_bringup.runconfig import RunConfig

from .test_runconfig import config_of


def plan_of(tmp_path: Path, *argv: str) -> tuple[RunConfig, LaunchPlan]:
    config = config_of(tmp_path, *argv)
    return config, launch_plan(config)


def slave_ids(plan: LaunchPlan) -> list[int]:
    return [i for spec in plan.slave_processes for i in spec.slaves]


def test_one_process_per_slave(tmp_path):
    config, plan = plan_of(tmp_path, '--slaves-per-process', '1')
    assert plan.names == ('world_sim', 'slave_1', 'slave_2', 'slave_3', 'slave_4', 'slave_5',
                          'slave_6', 'master_bridge', 'safety_watchdog')
    for i, spec in enumerate(plan.slave_processes, start=1):
        assert (spec.package, spec.executable) == ('swarm_slave_node', 'slave')
        assert spec.slaves == (i,)
        assert spec.parameters['slave_id'] == i and spec.arguments == ('--executor', 'events')
        assert spec.parameters['design_file'] == str(tmp_path / 'design.json')
        assert spec.parameters['scenario_file'] == str(tmp_path / 'scenario.yaml')
        assert spec.parameters['controller'] == 'tree_connectivity'
    assert slave_ids(plan) == [1, 2, 3, 4, 5, 6]
    assert plan.slaves_of() == {f'slave_{i}': (i,) for i in range(1, 7)}


def test_composed_slaves_run_k_per_slave_group_process(tmp_path):
    _, plan = plan_of(tmp_path, '--slaves-per-process', '3', '--executor', 'single')
    groups = plan.slave_processes
    assert [(s.name, s.executable, s.slaves) for s in groups] == [
        ('slaves_1-3', 'slave_group', (1, 2, 3)), ('slaves_4-6', 'slave_group', (4, 5, 6))]
    assert groups[0].arguments == ('--slaves', '1-3', '--executor', 'single')
    assert 'slave_id' not in groups[0].parameters
    assert plan['world_sim'].arguments == ('--executor', 'single')


def test_the_world_and_the_bridge_get_the_runs_parameters(tmp_path):
    _, plan = plan_of(tmp_path, '--duration', '4', '--relay-drop', '0.25', '--relay-delay', '2',
                      '--fault-seed', '3', '--monitor-every', '5', '--on-overload', 'stop')
    world = plan['world_sim']
    assert (world.package, world.executable) == ('world_sim_node', 'world_sim')
    assert {k: world.parameters[k] for k in (
        'clock_mode', 'duration', 'relay_drop_probability', 'relay_delay_steps', 'fault_seed',
        'monitor_every', 'on_overload', 'design_compute_delay_steps', 'exit_at_end')} == {
        'clock_mode': 'lockstep', 'duration': 4.0, 'relay_drop_probability': 0.25,
        'relay_delay_steps': 2, 'fault_seed': 3, 'monitor_every': 5, 'on_overload': 'stop',
        'design_compute_delay_steps': 0, 'exit_at_end': True}
    bridge = plan['master_bridge']
    assert (bridge.package, bridge.executable) == ('master_bridge_node', 'master_bridge')
    assert dict(bridge.parameters) == {'scenario_file': str(tmp_path / 'scenario.yaml'),
                                       'mode': 'profile', 'use_sim_time': True,
                                       'design_file': str(tmp_path / 'design.json'),
                                       'wait_for_watchdog': False}


@pytest.mark.parametrize('drive, mode', [(None, 'profile'), ('twist', 'twist'),
                                         ('keyboard', 'twist'), ('joy', 'joy'),
                                         ('wrench', 'topic')])
def test_the_drive_mode_sets_the_bridge_and_the_clock(tmp_path, drive, mode):
    _, plan = plan_of(tmp_path, *(['--drive', drive] if drive else []))
    assert plan['master_bridge'].parameters['mode'] == mode
    world = plan['world_sim'].parameters
    assert world['clock_mode'] == ('realtime' if drive else 'lockstep')
    assert world['design_compute_delay_steps'] == (1 if drive else 0)
    assert world['duration'] == (0.0 if drive else 30.0)  # a session is open-ended
    assert all(s.parameters['clock_mode'] == world['clock_mode'] for s in plan.slave_processes)


@pytest.mark.parametrize('per_process', [1, 3])
def test_no_slave_is_subscribed_to_the_clock(tmp_path, per_process):
    """A slave's time is its own state's stamp: only the bridge (its force profile is a
    function of sim time) runs on /clock, so a /clock write has 2 readers, not N + 2."""
    _, plan = plan_of(tmp_path, '--slaves-per-process', str(per_process))
    assert {s.name for s in plan.processes if s.parameters.get('use_sim_time')} == \
        {'master_bridge'}
    assert len(plan.slave_processes) == -(-6 // per_process)


@pytest.mark.parametrize('priority', [0, 50])
def test_rt_priority_puts_the_control_loop_under_sched_fifo(tmp_path, priority):
    """World, slaves, bridge and safety watchdog under ``chrt --fifo P``; nothing else (the
    recorder runs in the runner itself), and no prefix at all without the option."""
    _, plan = plan_of(tmp_path, '--mode', 'realtime', '--rt-priority', str(priority),
                      '--slaves-per-process', '3', '--live', '0')
    expected = ('chrt', '--fifo', '50') if priority else ()
    assert {s.name: s.prefix for s in plan.processes} == {
        'world_sim': expected, 'slaves_1-3': expected, 'slaves_4-6': expected,
        'master_bridge': expected, 'safety_watchdog': expected, 'live_view': ()}


def test_the_safety_watchdog_runs_on_sim_time_unless_left_out(tmp_path):
    _, plan = plan_of(tmp_path, '--duration', '7')
    watchdog = plan['safety_watchdog']
    assert (watchdog.package, watchdog.executable, watchdog.host) == \
        ('swarm_safety', 'safety_watchdog', 0)
    assert {k: watchdog.parameters[k] for k in ('time_base', 'duration',
                                                'stop_on_slave_death')} == \
        {'time_base': 'stamp', 'duration': 7.0, 'stop_on_slave_death': True}
    _, tolerant = plan_of(tmp_path, '--tolerate-slave-death')
    assert tolerant['safety_watchdog'].parameters['stop_on_slave_death'] is False
    _, without = plan_of(tmp_path, '--no-safety')
    assert 'safety_watchdog' not in without.names


def test_the_live_view_is_one_more_process_and_one_more_state_reader(tmp_path):
    _, plan = plan_of(tmp_path, '--live', '9000')
    view = plan['live_view']
    assert (view.package, view.executable, view.slaves) == ('swarm_bringup', 'live_view', ())
    assert view.parameters['port'] == 9000
    assert all(s.parameters['min_state_subscribers'] == 2 for s in plan.slave_processes)
    _, without = plan_of(tmp_path)
    assert 'live_view' not in without.names
    assert all(s.parameters['min_state_subscribers'] == 1 for s in without.slave_processes)


def test_on_this_host_every_process_stays_on_localhost_in_the_runs_domain(tmp_path):
    _, plan = plan_of(tmp_path)
    for spec in plan.processes:
        assert spec.host == 0
        assert dict(spec.env) == {'ROS_DOMAIN_ID': '42',
                                  'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                                  'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
                                  'FASTRTPS_DEFAULT_PROFILES_FILE': processes.dds_profiles()}
    assert plan.names_by_host() == {0: ['world_sim', 'master_bridge', RECORDER,
                                        *[s.name for s in plan.slave_processes],
                                        'safety_watchdog']}


def test_hosts_run_the_slaves_and_discover_over_the_subnet(tmp_path):
    _, plan = plan_of(tmp_path, '--hosts', '3', '--slaves-per-process', '2')
    assert [(s.name, s.host, s.slaves) for s in plan.slave_processes] == [
        ('slaves_1-2', 1, (1, 2)), ('slave_3', 1, (3,)),
        ('slaves_4-5', 2, (4, 5)), ('slave_6', 2, (6,))]
    for spec in plan.processes:
        assert spec.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
        assert ('FASTDDS_BUILTIN_TRANSPORTS' in spec.env) == (spec.host != 0)
    assert plan['world_sim'].host == plan['master_bridge'].host == 0
    assert plan.names_by_host() == {0: ['world_sim', 'master_bridge', RECORDER,
                                        'safety_watchdog'],
                                    1: ['slaves_1-2', 'slave_3'],
                                    2: ['slaves_4-5', 'slave_6']}


def test_a_host_map_of_scattered_slaves_keeps_the_ids_as_data(tmp_path):
    host_map = tmp_path / 'hosts.yaml'
    host_map.write_text("hosts: {1: [1, 3, 5], 2: '2,4,6'}\n")
    _, plan = plan_of(tmp_path, '--hosts', '3', '--host-map', str(host_map),
                      '--slaves-per-process', '3')
    assert plan.slaves_of() == {'slaves_1,3,5': (1, 3, 5), 'slaves_2,4,6': (2, 4, 6)}
    assert plan['slaves_1,3,5'].arguments[:2] == ('--slaves', '1,3,5')
    assert sorted(slave_ids(plan)) == [1, 2, 3, 4, 5, 6]


def test_the_plan_is_pure_and_starts_nothing(tmp_path, monkeypatch):
    def no_process(*args, **kwargs):
        raise AssertionError('the plan started a process')
    monkeypatch.setattr(processes.subprocess, 'Popen', no_process)
    monkeypatch.setattr(processes.subprocess, 'run', no_process)
    config = config_of(tmp_path, '--slaves-per-process', '2')
    assert launch_plan(config) == launch_plan(config)
    assert not (tmp_path / 'logs').exists() and not list(tmp_path.iterdir())
    spec = launch_plan(config)['world_sim']
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.name = 'other'  # type: ignore[misc]
    with pytest.raises(TypeError):
        spec.parameters['duration'] = 1.0  # type: ignore[index]


def test_a_namespace_places_every_process_and_none_in_the_root(tmp_path):
    _, root = plan_of(tmp_path)
    assert all(spec.ros_arguments == () for spec in root.processes)
    _, placed = plan_of(tmp_path, '--namespace', '/fleet_a', '--live', '8765')
    expected = ('-r', '__ns:=/fleet_a', '-r', '/clock:=/fleet_a/clock')
    assert placed.names == root.names + ('live_view',)
    assert all(spec.ros_arguments == expected for spec in placed.processes)

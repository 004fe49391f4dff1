"""The runner's supervision rules with a fake process group (no processes, no ROS)."""

from __future__ import annotations

from swarm_bringup.rundata import RunData
from swarm_bringup.supervisor import EXIT_NODE_DIED, Supervisor

from .test_design import DEFAULT


class FakeGroup:
    def __init__(self) -> None:
        self.ended: list[tuple[str, int]] = []

    def exited(self) -> list[tuple[str, int]]:
        return list(self.ended)

    def tail(self, name: str) -> str:
        return f'last words of {name}'


def _supervisor(tolerate: bool = False, limit: float = 100.0):
    group, said = FakeGroup(), []
    data = RunData(DEFAULT)
    data.last_status['sim_time'] = 2.5
    # process name -> slaves: the launch plan's data (names are never parsed)
    slaves_of = {'slave_3': (3,), 'slaves_4-6': (4, 5, 6)}
    return group, said, Supervisor(group, data, limit, tolerate, say=said.append,
                                   slaves_of=slaves_of)


def test_the_run_ends_when_the_world_finishes_after_draining_the_last_steps():
    group, said, sup = _supervisor()
    drained = []
    assert sup.poll(1.0, lambda: drained.append(1))
    group.ended = [('world_sim', 0)]
    assert not sup.poll(2.0, lambda: drained.append(1))
    assert drained == [1] and sup.code == 0 and sup.reason == 'finished' and not said


def test_a_dead_node_stops_the_run_with_its_log():
    group, said, sup = _supervisor()
    group.ended = [('slave_3', -9)]
    assert not sup.poll(4.0, lambda: None)
    assert sup.code == EXIT_NODE_DIED and sup.reason.startswith('node slave_3 died (exit code -9)')
    assert sup.events[0] == {'event': 'node_died', 'node': 'slave_3', 'exit_code': -9,
                             'sim_time': 2.5, 'wall_time': 4.0}
    assert 'last words of slave_3' in said[0]


def test_a_dead_slave_is_tolerated_when_asked_but_a_dead_world_is_not():
    group, said, sup = _supervisor(tolerate=True)
    group.ended = [('slave_3', 1)]
    assert sup.poll(4.0, lambda: None) and sup.tolerated == {'slave_3'}
    assert 'continuing without it' in said[0]
    assert sup.poll(5.0, lambda: None) and len(sup.events) == 1  # reported once
    group.ended.append(('world_sim', 0))
    assert not sup.poll(6.0, lambda: None) and sup.code == 0  # the world's end ends the run
    group2, _, sup2 = _supervisor(tolerate=True)
    group2.ended = [('world_sim', 1)]
    assert not sup2.poll(1.0, lambda: None) and sup2.code == EXIT_NODE_DIED


def test_the_wall_clock_limit_ends_the_run():
    _, said, sup = _supervisor(limit=10.0)
    assert sup.poll(9.0, lambda: None)
    assert not sup.poll(11.0, lambda: None)
    assert sup.reason == 'timed out after 10 s wall time' and sup.code == EXIT_NODE_DIED


def test_deaths_are_dated_by_the_last_step_the_slave_answered():
    _, _, sup = _supervisor(tolerate=True)
    sup.data.last_step[2] = 1.96
    sup.events.append({'event': 'node_died', 'node': 'slave_3', 'sim_time': 2.5})
    sup.date_deaths()
    assert sup.events[0]['sim_time'] == 1.96 and sup.events[0]['noticed_at_sim_time'] == 2.5
    sup.data.last_step[2] = 1.5
    sup.date_deaths()  # dated once: a second source does not re-date it
    assert sup.events[0]['sim_time'] == 1.96 and sup.events[0]['noticed_at_sim_time'] == 2.5


def test_a_dead_slave_group_is_dated_by_the_last_step_any_of_its_slaves_answered():
    _, _, sup = _supervisor(tolerate=True)
    sup.data.last_step.update({3: 1.90, 4: 1.94, 5: 1.92})
    sup.events.append({'event': 'node_died', 'node': 'slaves_4-6', 'sim_time': 2.5})
    sup.date_deaths()
    assert sup.events[0]['sim_time'] == 1.94


def test_a_blocked_ros_teardown_does_not_hang_the_runner(monkeypatch):
    import threading
    import time as clock
    from swarm_bringup import session
    release = threading.Event()

    finished = threading.Event()

    class StuckExecutor:
        def remove_node(self, node) -> None:
            release.wait(30)  # what a blocked DDS call looks like from here

    class Recorder:
        def destroy_node(self) -> None:
            finished.set()

    monkeypatch.setattr(session, 'TEARDOWN_BLOCKED', False)
    monkeypatch.setattr(session.rclpy, 'try_shutdown', lambda context=None: None)
    started = clock.monotonic()
    session.shut_down_ros(StuckExecutor(), Recorder(), None, limit=0.5)
    assert clock.monotonic() - started < 5 and session.TEARDOWN_BLOCKED
    release.set()  # the teardown then completes on its own
    assert finished.wait(10)


GIL_HOLDING_TEARDOWN = '''
import ctypes, sys
from pathlib import Path
from swarm_bringup import session
session.rclpy.try_shutdown = lambda context=None: None

class StuckExecutor:
    def remove_node(self, node):
        ctypes.PyDLL(None).sleep(60)  # a native call that blocks and keeps the GIL

class Recorder:
    def destroy_node(self):
        pass

session.shut_down_ros(StuckExecutor(), Recorder(), None, limit=0.5,
                       report=Path(sys.argv[1]))
print('not reached')
'''


def test_a_teardown_blocked_while_holding_the_gil_still_ends_the_runner(tmp_path):
    """No Python thread can time out a native call that keeps the GIL: the C watchdog ends
    the process (exit 1) within limit + 5 s and says why in the report file."""
    import subprocess
    import sys
    import time as clock
    report = tmp_path / 'ros_teardown_blocked.txt'
    started = clock.monotonic()
    import os
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(p for p in sys.path if p)}
    done = subprocess.run([sys.executable, '-c', GIL_HOLDING_TEARDOWN, str(report)],
                          capture_output=True, text=True, timeout=50, env=env)
    assert clock.monotonic() - started < 40
    assert done.returncode == 1 and 'not reached' not in done.stdout
    text = report.read_text()
    assert 'the ROS teardown blocked inside Fast DDS' in text and 'remove_node' in text


def test_a_teardown_that_finishes_leaves_no_report(tmp_path, monkeypatch):
    from swarm_bringup import session
    monkeypatch.setattr(session.rclpy, 'try_shutdown', lambda context=None: None)
    report = tmp_path / 'ros_teardown_blocked.txt'
    session.shut_down_ros(None, None, None, limit=5.0, report=report)
    assert not report.exists()


def test_which_slaves_a_process_runs_is_the_plans_data_not_its_name():
    """A tolerated death marks dead the slaves the plan gave the process, whatever its name;
    a process the plan gives no slave is no slave process, even if named like one."""
    group, said = FakeGroup(), []
    told = []
    sup = Supervisor(group, RunData(DEFAULT), 100.0, True, say=said.append,
                     slaves_of={'robots_a': (2, 5)}, on_slave_death=told.append)
    group.ended = [('robots_a', 1)]
    assert sup.poll(1.0, lambda: None) and sup.dead_slaves == [2, 5] and told == [[2, 5]]
    group.ended.append(('slave_1', 1))
    assert not sup.poll(2.0, lambda: None) and sup.code == EXIT_NODE_DIED
    assert sup.reason.startswith('node slave_1 died')


def test_a_run_that_discovers_nothing_ends_naming_what_it_did_not_see():
    _group, said, sup = _supervisor()
    sup.placement = {1: (1, 2, 3), 2: (4, 5, 6)}
    sup.network = object()  # --hosts: the slaves' hosts are named
    sup.startup_timed_out(61.0, ['slave_1/odom', 'slave_5/cmd_force', 'operator/force'], 60.0,
                          'Check the network.')
    assert sup.code == EXIT_NODE_DIED
    assert sup.reason == ('discovery incomplete after 60 s: nothing from slaves 1,5 (on hosts '
                          '1, 2); no publisher of operator/force; the run did not start')
    assert said == [f'experiment: error: {sup.reason}. Check the network.']
    assert sup.events == [{'event': 'startup_timeout', 'wall_time': 61.0, 'slaves': [1, 5],
                           'unmatched': ['slave_1/odom', 'slave_5/cmd_force',
                                         'operator/force']}]
    _group, said, one_host = _supervisor()
    one_host.startup_timed_out(61.0, ['slave_4/odom'], 60.0)
    assert said == ['experiment: error: discovery incomplete after 60 s: nothing from slave '
                    '4; the run did not start.']

"""An operator's session, as an operator runs it: ``experiment --drive DEVICE``, commands
from the device for a few seconds, the input stopped (or the deadman released), the session
ended by Ctrl-C, SIGTERM or ``q``; then the bag alone is checked, and that nothing is left
running."""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import time
from typing import Callable

from geometry_msgs.msg import Twist, WrenchStamped
import numpy as np
import pytest
from sensor_msgs.msg import Joy
from swarm_bringup.bag import read_messages, read_metadata
from swarm_bringup.processes import executable, ros_environment
from swarm_bringup.rundata import load_recorded_run
from swarm_ros_common import stamp_ns
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario

from .harness import child_pid, DEFAULT_SCENARIO, fresh_domain_id, Probe

SECOND = 1_000_000_000


def processes() -> list[tuple[int, str, str]]:
    """(pid, command line, state) of every running process (from /proc)."""
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
            state = (entry / 'stat').read_text().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        found.append((int(entry.name), cmdline, state))
    return found


def _processes_mentioning(text: str) -> list[str]:
    """Command lines of running processes that mention ``text`` (the session's folder)."""
    return [cmdline for _pid, cmdline, state in processes() if text in cmdline and state != 'Z']


def _wait_until_gone(text: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while _processes_mentioning(text):
        if time.monotonic() > deadline:
            raise AssertionError(f'still running: {_processes_mentioning(text)}')
        time.sleep(0.1)


def _never_slowed_for(world_log: str, slave: str, since_ns: int) -> None:
    """The world did not slow down for ``slave`` from sim time ``since_ns`` on (the moment it
    was killed or stopped): every slow-down it logged names the sender that was late, and
    none after that moment names that one. (On a busy machine the world may slow down for
    live slaves, ``slave`` included while it was alive, for example at start-up; it must not
    for a dead or silent one, whose stale stamp used to count as lateness and cut the
    real-time factor to 0.02.)"""
    slowed = [line for line in world_log.splitlines() if '(slowed: ' in line]
    assert all(' from slave_' in line or 'late force (the latest' in line
               for line in slowed), slowed
    after = [line for line in slowed if _sim_time_of(line) >= since_ns / SECOND]
    assert not [line for line in after if f'from {slave} ' in line or
                f'from {slave})' in line], slowed


def _sim_time_of(line: str) -> float:
    """The sim time a world log line names (``t = 2.340 s:``); infinity when it names none."""
    found = re.search(r't = ([0-9.]+) s:', line)
    return float(found.group(1)) if found else float('inf')


class Session:
    """``experiment --drive`` as a child process, with a probe in its domain."""

    def __init__(self, out: Path, drive: str, *extra: str, stdin=subprocess.DEVNULL,
                 scenario: Path = DEFAULT_SCENARIO) -> None:
        self.out = out
        self.domain = fresh_domain_id()
        self.probe = Probe(self.domain)
        self.forces = self.probe.subscribe(topics.OPERATOR_FORCE, WrenchStamped)
        args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
                str(out), '--domain-id', str(self.domain), '--drive', drive, *extra]
        self.log = (out.parent / f'{out.name}_runner.log').open('w')
        self.proc = subprocess.Popen(args, stdin=stdin, stdout=self.log,
                                     stderr=subprocess.STDOUT, start_new_session=True,
                                     env=ros_environment(self.domain, dict(os.environ)))

    def now(self) -> int:
        """Sim time [ns] of the newest operator force seen (the bridge ticks with /clock)."""
        return stamp_ns(self.forces[-1].header.stamp) if self.forces else -1

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        def check() -> bool:
            if self.proc.poll() is not None:
                raise AssertionError(f'the session ended (exit {self.proc.returncode}) while '
                                     f'waiting for {what}:\n{self.output()[-3000:]}')
            return predicate()
        self.probe.spin_until(check, timeout, what)

    def drive_for(self, sim_seconds: float, publish: Callable[[], None],
                  rate: float = 20.0, timeout: float = 120.0) -> tuple[int, int]:
        """Publish commands at ``rate`` Hz for ``sim_seconds`` of sim time; (start, end)."""
        last = [0.0]

        def tick() -> None:
            if time.monotonic() - last[0] >= 1.0 / rate:
                publish()
                last[0] = time.monotonic()
        self.spin_until(lambda: self.now() >= 0, timeout, 'the first operator force')
        start = self.now()
        self.spin_until(lambda: (tick(), self.now() >= start + int(sim_seconds * SECOND))[1],
                        timeout, f'{sim_seconds} s of driving')
        return start, self.now()

    def wait(self, sim_seconds: float, timeout: float = 60.0) -> int:
        target = self.now() + int(sim_seconds * SECOND)
        self.spin_until(lambda: self.now() >= target, timeout, f'{sim_seconds} s more')
        return self.now()

    def end(self, sig: int = signal.SIGINT, timeout: float = 180.0) -> int:
        self.probe.close()
        self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self.log.close()

    def output(self) -> str:
        if not self.log.closed:
            self.log.flush()
        return (self.out.parent / f'{self.out.name}_runner.log').read_text()


def _check_the_record(out: Path, drive: str, pushed: tuple[int, int], released: int,
                      direction: np.ndarray) -> dict:
    """From the bag alone: the swarm moved along ``direction`` while pushed, every link kept,
    |f| <= f_bar throughout and f = 0 from ``released`` (+ the bridge's 0.5 s input timeout
    and a margin) on; the metadata says what ran."""
    scenario, design, data = load_recorded_run(out / 'run.mcap')
    meta = read_metadata(out / 'run.mcap')['run']
    assert (meta['drive'], meta['clock_mode'], meta['controller']) == \
        (drive, 'realtime', 'tree_connectivity')
    # designed for the realtime loop: forces on time, some of them a period late
    assert design.compute_delay_steps == int(design.compute_delay_steps) >= 0  # the simulator
    assert design.covered_lateness_steps == design.compute_delay_steps + 1
    series = data.series()
    t = (series['t'] * SECOND).round().astype(np.int64)
    f = series['f']
    assert np.linalg.norm(f, axis=1).max() <= scenario.f_bar * (1 + 1e-9)
    during = (t > pushed[0] + SECOND // 2) & (t <= pushed[1])
    assert np.linalg.norm(f[during], axis=1).max() >= 0.4 * scenario.f_bar  # it did push
    # from the bridge's 0.5 s input timeout on (the probe's view of sim time may lag the world's
    # on a busy machine)
    after = t > released + 5 * SECOND // 4
    assert after.sum() > 10 and not np.abs(f[after]).any(), 'force left on after the input'
    centroid = series['x'].mean(axis=1)
    start, end = np.searchsorted(t, pushed[0]), np.searchsorted(t, pushed[1]) - 1
    moved = centroid[end] - centroid[start]
    along = float(moved @ direction)
    across = float(np.linalg.norm(moved - along * direction))
    assert along > 0.02 and along > 3 * across, (moved, direction)
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['connectivity_preserved'] and metrics['complete'], metrics['end_reason']
    assert 'ended by the operator' in metrics['end_reason']
    return metrics


def test_a_twist_session_driven_then_ended_with_ctrl_c_leaves_a_complete_record(tmp_path):
    out = tmp_path / 'twist'
    session = Session(out, 'twist')
    command = session.probe.publisher(topics.OPERATOR_COMMAND, Twist)
    fast = Twist()
    fast.linear.x = 2.0  # asks 10 N: saturated at f_bar = 5 N
    try:
        pushed = session.drive_for(4.0, lambda: command.publish(fast))
        session.wait(3.0)  # no more commands: the bridge zeroes f after 0.5 s
    finally:
        code = session.end(signal.SIGINT)
    assert code == 0, session.output()[-3000:]
    metrics = _check_the_record(out, 'twist', pushed, pushed[1], np.array([1.0, 0.0]))
    assert [e['how'] for e in metrics['events'] if e['event'] == 'ended_by_operator'] == \
        ['Ctrl-C']
    for figure in ('links', 'energy', 'trajectories'):
        assert (out / f'{figure}.png').stat().st_size > 0
    commands = list(read_messages(out / 'run.mcap', {topics.OPERATOR_COMMAND}))
    assert commands and commands[0][1] == 'geometry_msgs/msg/Twist'  # the device is recorded
    _wait_until_gone(str(out))
    # the record alone gives the same metrics again
    replot = subprocess.run([str(executable('swarm_bringup', 'replot')), str(out / 'run.mcap'),
                             '--out', str(tmp_path / 'replot')], capture_output=True, text=True,
                            timeout=300)
    assert replot.returncode == 0, replot.stderr
    again = json.loads((tmp_path / 'replot' / 'metrics.json').read_text())
    assert again['max_link_distance'] == metrics['max_link_distance']
    assert (again['controller'], again['mode'], again['input_mode']) == \
        ('tree_connectivity', 'realtime', 'twist')


def test_a_twist_command_of_0_3_m_s_moves_the_swarm_at_0_3_m_s(tmp_path):
    """Velocity input means velocity: the bridge tracks the command with slave 1, so the
    centroid moves at the commanded speed (within 30 %, from the bag) while the design can
    follow it, and |f| <= f_bar throughout."""
    out = tmp_path / 'speed'
    session = Session(out, 'twist', '--no-plots')
    command = session.probe.publisher(topics.OPERATOR_COMMAND, Twist)
    cruise = Twist()
    cruise.linear.x = 0.3
    try:
        pushed = session.drive_for(8.0, lambda: command.publish(cruise))
    finally:
        code = session.end(signal.SIGINT)
    assert code == 0, session.output()[-3000:]
    output = session.output()
    assert 'the design follows at ' in output and 'tracked up to ' in output  # at the start
    scenario, _design, data = load_recorded_run(out / 'run.mcap')
    series = data.series()
    t = (series['t'] * SECOND).round().astype(np.int64)
    assert np.linalg.norm(series['f'], axis=1).max() <= scenario.f_bar * (1 + 1e-9)
    centroid = series['x'].mean(axis=1)
    # the last half of the drive: the swarm has reached the commanded speed
    first, last = np.searchsorted(t, pushed[0] + 4 * SECOND), np.searchsorted(t, pushed[1]) - 1
    assert last > first + 50, (first, last)
    velocity = (centroid[last] - centroid[first]) / ((t[last] - t[first]) / SECOND)
    assert velocity[0] == pytest.approx(0.3, rel=0.3), velocity
    assert abs(velocity[1]) < 0.1 * velocity[0], velocity
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['connectivity_preserved'] and metrics['unit'] == 'm'


def test_a_joystick_session_moves_only_while_the_deadman_is_held(tmp_path):
    out = tmp_path / 'joy'
    session = Session(out, 'joy', '--no-plots')
    joy = session.probe.publisher(topics.OPERATOR_JOY, Joy)
    held = Joy(axes=[-1.0, 0.0], buttons=[1])  # left stick sideways (axis 0: y), deadman held
    released = Joy(axes=[-1.0, 0.0], buttons=[0])  # the stick still deflected
    try:
        pushed = session.drive_for(4.0, lambda: joy.publish(held))
        start = session.now()
        session.drive_for(2.5, lambda: joy.publish(released))
    finally:
        code = session.end(signal.SIGTERM)
    assert code == 0, session.output()[-3000:]
    # the deadman released zeroes the force at once, while the joy node still publishes
    _check_the_record(out, 'joy', pushed, start - 3 * SECOND // 4, np.array([0.0, -1.0]))
    _wait_until_gone(str(out))


def test_a_keyboard_session_in_a_terminal_ends_with_q(tmp_path):
    out = tmp_path / 'keys'
    master, slave = os.openpty()
    session = Session(out, 'keyboard', '--no-plots', stdin=slave)
    os.close(slave)
    try:
        session.spin_until(lambda: session.now() > SECOND, 120, 'the session to run')
        os.write(master, b'w')
        session.spin_until(lambda: session.forces[-1].wrench.force.x > 2.0, 30,
                           'w to push along +x (0.5 m/s: tracked from rest, > 2.5 N)')
        os.write(master, b'q')
        code = session.proc.wait(timeout=180)
    finally:
        if session.proc.poll() is None:
            session.end(signal.SIGKILL)
        os.close(master)
    assert code == 0, session.output()[-3000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    ended = [e for e in metrics['events'] if e['event'] == 'ended_by_operator']
    assert [e['how'] for e in ended] == ['q pressed']
    # the record ends at q (it went on for another 2.8 s of sim time, waiting for a quiet
    # moment that a running world never gives); at most half a wall second at real time
    assert metrics['sim_time'] - ended[0]['sim_time'] < 1.5, (metrics['sim_time'], ended)
    _scenario, _design, data = load_recorded_run(out / 'run.mcap')
    f = data.series()['f']
    assert 2.0 < f[:, 0].max() <= 5.0 + 1e-9  # the key's push, tracked: at most f_bar
    # w commands +x: the keyboard's own command in the record. The operator force is the
    # tracking force gain (v_cmd - v_1), whose direction also carries slave 1's sideways
    # motion with the swarm (21 degrees off +x seen in CI, q pressed 1 s into the session):
    # only its x component is asserted
    commands = [m for _t, _ty, _w, m in read_messages(out / 'run.mcap', {topics.OPERATOR_COMMAND})]
    moving = [(m.linear.x, m.linear.y) for m in (getattr(c, 'twist', c) for c in commands)
              if m.linear.x or m.linear.y]
    assert moving and all(x > 0 and y == 0 for x, y in moving), moving[:5]
    assert metrics['push_direction'][0] > 0.5, metrics['push_direction']
    _wait_until_gone(str(out))


def test_a_session_with_a_duration_ends_by_itself(tmp_path):
    out = tmp_path / 'timed'
    # 5 s: the probe counts its 1.5 s of driving from the first force it sees, which on a
    # loaded machine came 1.6 s into a 3 s run (CI): the run ended first
    session = Session(out, 'wrench', '--no-plots', '--duration', '5')
    wrench = session.probe.publisher(topics.MASTER_WRENCH_INPUT, WrenchStamped)
    push = WrenchStamped()
    push.wrench.force.x = 50.0  # a haptic device asking too much: bounded at f_bar
    try:
        session.drive_for(1.5, lambda: wrench.publish(push))
        code = session.proc.wait(timeout=120)
    finally:
        if session.proc.poll() is None:
            session.end(signal.SIGKILL)
        session.log.close()
    assert code == 0, session.output()[-3000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['sim_time'] == pytest.approx(5.0) and metrics['complete']
    assert metrics['end_reason'] == 'finished'
    scenario, _design, data = load_recorded_run(out / 'run.mcap')
    f = np.linalg.norm(data.series()['f'], axis=1)
    assert f.max() == pytest.approx(scenario.f_bar)  # saturated where it enters
    _wait_until_gone(str(out))


def test_nothing_is_left_running_when_the_runner_itself_is_killed(tmp_path):
    out = tmp_path / 'killed'
    session = Session(out, 'twist', '--no-plots')
    try:
        session.spin_until(lambda: session.now() >= SECOND // 2, 120, 'the session to run')
        assert _processes_mentioning(str(out))
    finally:
        session.end(signal.SIGKILL, timeout=30)
    _wait_until_gone(str(out))  # the children follow their parent (PR_SET_PDEATHSIG)


def test_a_robot_dying_in_a_driven_session_costs_the_others_a_few_periods(tmp_path):
    out = tmp_path / 'death'
    session = Session(out, 'twist', '--no-plots', '--tolerate-slave-death',
                      '--slaves-per-process', '1')
    command = session.probe.publisher(topics.OPERATOR_COMMAND, Twist)
    push = Twist()
    push.linear.x = 0.5
    try:
        session.drive_for(2.0, lambda: command.publish(push))
        os.kill(child_pid(session.proc.pid, 'slave_id:=6'), signal.SIGKILL)
        killed = session.now()
        session.drive_for(4.0, lambda: command.publish(push))
    finally:
        code = session.end(signal.SIGINT)
    assert code == 0, session.output()[-3000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    scenario = load_scenario(DEFAULT_SCENARIO)
    world = (out / 'logs' / 'world_sim.log').read_text()
    assert 'slave_6: its process ended (reported by the runner)' in world
    _never_slowed_for(world, 'slave_6', killed)
    # every link but the dead slave's (3-6) is kept
    kept = [link for link in metrics['links'] if 6 not in (link['i'], link['j'])]
    assert len(kept) == len(scenario.tree.edges) - 1 and not any(k['broken'] for k in kept)
    assert metrics['sim_time'] > killed / SECOND + 3.5


def test_a_slave_that_goes_silent_is_absent_on_the_wall_clock_not_an_overload(tmp_path):
    """SIGSTOP: the process is alive (the runner sees no death), it just sends nothing. The
    world must not take its stale stamp for lateness; it takes it for absent after
    ``silent_after`` (0.5 s) of wall time."""
    out = tmp_path / 'silent'
    session = Session(out, 'twist', '--no-plots', '--tolerate-slave-death',
                      '--slaves-per-process', '1')
    command = session.probe.publisher(topics.OPERATOR_COMMAND, Twist)
    push = Twist()
    push.linear.x = 0.5
    victim = None
    try:
        session.drive_for(2.0, lambda: command.publish(push))
        victim = child_pid(session.proc.pid, 'slave_id:=6')
        os.kill(victim, signal.SIGSTOP)
        stopped = session.now()
        session.drive_for(3.0, lambda: command.publish(push))
    finally:
        if victim is not None:
            os.kill(victim, signal.SIGKILL)
        code = session.end(signal.SIGINT)
    assert code == 0, session.output()[-3000:]
    world = (out / 'logs' / 'world_sim.log').read_text()
    assert 'slave_6: no force for 0.5 s (wall clock); absent' in world
    _never_slowed_for(world, 'slave_6', stopped)


def test_foxglove_teleop_drives_a_live_session(tmp_path):
    """``--drive twist --live``: a Foxglove client's Teleop panel publishes /cmd_vel through
    the live view, and the swarm is pushed by it."""
    import struct
    from .test_live_view import _connect, _free_port, MESSAGE_DATA
    port = _free_port()
    out = tmp_path / 'live'
    session = Session(out, 'twist', '--no-plots', '--live', str(port))
    payload = json.dumps({'linear': {'x': 0.6, 'y': 0.0, 'z': 0.0},
                          'angular': {'x': 0.0, 'y': 0.0, 'z': 0.0}}).encode()
    try:
        session.spin_until(lambda: session.now() >= 0, 120, 'the session to run')
        with _connect(port, time.monotonic() + 60) as ws:
            ws.send(json.dumps({'op': 'advertise', 'channels': [
                {'id': 3, 'topic': topics.OPERATOR_COMMAND, 'encoding': 'json',
                 'schemaName': 'geometry_msgs/msg/Twist'}]}))
            last = [0.0]

            def teleop_panel() -> bool:
                if time.monotonic() - last[0] > 0.1:  # the panel publishes at 10 Hz
                    ws.send(struct.pack('<BI', MESSAGE_DATA, 3) + payload)
                    last[0] = time.monotonic()
                return session.forces[-1].wrench.force.x > 2.0
            session.spin_until(teleop_panel, 60, 'the panel to push slave 1 (0.6 m/s)')
    finally:
        code = session.end(signal.SIGINT)
    assert code == 0, session.output()[-3000:]
    view_log = (out / 'logs' / 'live_view.log').read_text()
    assert 'Callback failed' not in view_log, view_log
    _wait_until_gone(str(out))

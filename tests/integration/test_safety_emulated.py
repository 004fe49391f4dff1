"""The e-stop end to end on emulated hardware: ``experiment --plant emulated --drive twist``
on the emulated unicycles, pushed at f_bar, with faults injected into the emulator while the
swarm moves (``emulator/inject_faults``, times on the run clock). For each fault, from the bag
and metrics.json afterwards: the FIRST e-stop's rule and robot, every robot's ``cmd_vel``
zero from the e-stop until the resume, the master's force zero, a resume refused while a
pose is stale and accepted once it is fresh, a hostile ``false`` clearing nothing, the bag
readable and the metrics written."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
import signal
import time

from geometry_msgs.msg import PoseArray, TwistStamped
import numpy as np
import pytest
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from swarm_bringup.bag import read_messages, read_metadata
from swarm_ros_common import LATCHED_QOS
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import SafetyStatus

from .test_drive import processes, SECOND, Session
from .test_robots import GROUND_TRUTH, UNICYCLES

INJECT = 'emulator/inject_faults'
PERIOD_NS = 20_000_000  # the unicycles scenario's control period h


def _ns(stamp) -> int:
    return stamp.sec * SECOND + stamp.nanosec


class Driven:
    """A driven emulated session with a probe that pushes, injects faults and calls the
    watchdog's services."""

    def __init__(self, out, *extra: str) -> None:
        self.session = s = Session(out, 'twist', '--plant', 'emulated', *extra,
                                   scenario=UNICYCLES)
        self.epoch = None  # the run clock's epoch as the probe sees it (least lag) [ns]
        self.truth = s.probe.subscribe(GROUND_TRUTH, PoseArray, self._on_truth)
        self.commands = s.probe.subscribe('robot_1/cmd_vel', TwistStamped)
        self.status: list[SafetyStatus] = []
        s.probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS,
                                         self.status.append, LATCHED_QOS)
        self.push_pub = s.probe.publisher(topics.OPERATOR_COMMAND, TwistStamped)
        self.inject_pub = s.probe.publisher(INJECT, String)
        self.hostile = s.probe.node.create_publisher(Bool, topics.SAFETY_ESTOP, LATCHED_QOS)
        self.push = TwistStamped()
        self.push.twist.linear.x = 0.2  # f = f_bar along +x
        self.pushing = True
        self._last = 0
        self.early: list[tuple[int, int]] = []  # (e-stop, resume) before the fault [ns]

    def _on_truth(self, msg: PoseArray) -> None:
        offset = time.time_ns() - _ns(msg.header.stamp)
        self.epoch = offset if self.epoch is None else min(self.epoch, offset)

    def run_clock(self) -> int:
        """The newest ground-truth stamp: the emulator's run clock [ns]."""
        return _ns(self.truth[-1].header.stamp) if self.truth else -1

    def spin_until(self, predicate, what: str, timeout: float = 180.0) -> None:
        def tick() -> bool:
            if self.pushing and self.run_clock() - self._last >= SECOND // 20:
                self.push_pub.publish(self.push)
                self._last = self.run_clock()
            return predicate()
        self.session.spin_until(tick, timeout, what)

    def started(self) -> None:
        self.spin_until(lambda: self.truth and self.commands and self.status and
                        self.session.forces,
                        "the emulator, the bridges, the watchdog's status and the master")

    def settle(self, seconds: float = 2.0, tries: int = 4) -> None:
        """Push until ``seconds`` of run clock pass without an e-stop. On a loaded machine
        the start-up may starve the bridges (states every 3-5 periods, in turns) and the
        watchdog rightly stops on a pose that is late while the others' come: such a stop
        must be ``pose_stale``, is resumed as an operator would, and its window is checked
        like the fault's (``early``)."""
        for _ in range(tries):
            target = self.run_clock() + int(seconds * SECOND)
            self.spin_until(lambda: self.run_clock() >= target or self.status[-1].stopped,
                            f'{seconds} s without an e-stop')
            if not self.status[-1].stopped:
                return
            stop = self.status[-1]
            assert stop.rule == 'pose_stale', ('an e-stop before the fault', stop)
            resumed = self.resume_after_dropout(0, tries=20)
            self.spin_until(lambda: not self.status[-1].stopped, 'the resume in the status')
            self.early.append((int(stop.stopped_at * SECOND), resumed))
        raise AssertionError(f'{tries} e-stops before the fault: {self.early}')

    def trips(self) -> int:
        return self.status[-1].trips

    def after(self, seconds: float) -> None:
        """Push on until the run clock is ``seconds`` further."""
        target = self.run_clock() + int(seconds * SECOND)
        self.spin_until(lambda: self.run_clock() >= target, f'{seconds} s more of the run')

    def inject(self, robot: int, kind: str, duration: float) -> tuple[int, int]:
        """A fault half a second of run clock from now; its window [ns] on the run clock."""
        start = time.time_ns() - self.epoch + SECOND // 2  # not behind the probe's lag
        self.inject_pub.publish(String(data=f'{robot}:{kind}:{start / SECOND!r}:{duration}'))
        return start, start + int(duration * SECOND)

    def fault(self, robot: int, kind: str, duration: float) -> tuple[SafetyStatus, int, int]:
        """Inject a fault of ``robot``; the first e-stop after it, which must be pose_stale
        naming the robot and come no earlier than the fault; the fault's window [ns]."""
        before = self.trips()
        start, end = self.inject(robot, kind, duration)
        first = self.stopped()
        assert (first.rule, first.trips) == ('pose_stale', before + 1), first
        assert robot in first.slaves, first
        assert first.stopped_at * SECOND >= start, 'stopped before the fault'
        return first, start, end

    def stopped(self) -> SafetyStatus:
        self.spin_until(lambda: self.status and self.status[-1].stopped, 'the e-stop')
        return self.status[-1]

    def call(self, service: str) -> tuple[Trigger.Response, int, int]:
        """The answer, and the run clock before the call and when it came."""
        client = self.session.probe.node.create_client(Trigger, service)
        self.spin_until(client.service_is_ready, service)
        before = self.run_clock()
        future = client.call_async(Trigger.Request())
        self.spin_until(future.done, f'the answer of {service}')
        return future.result(), before, self.run_clock()

    def resume_after_dropout(self, robot: int, tries: int = 5) -> int:
        """Ask for a resume (as an operator would, again while another robot's pose is a
        moment late on the loaded machine; a resume wants every pose fresh by its age); never
        refused for ``robot`` once it is back. The run clock when the granted request was
        sent: the e-stop may clear (and the master push again) before the answer arrives."""
        for _ in range(tries):
            answer, sent, _ = self.call(topics.SAFETY_RESUME)
            if answer.success:
                return sent
            assert robot not in _stale_named(answer.message), answer.message
        raise AssertionError(f'resume refused {tries} times: {answer.message}')

    def end(self) -> int:
        return self.session.end(signal.SIGINT)


def _stale_named(message: str) -> list[int]:
    """The slaves a refused resume names as stale."""
    found = re.search(r'no fresh pose of slaves ([\d, ]+) for', message)
    return [int(k) for k in found.group(1).split(',')] if found else []


def _commands(path, epoch_ns: int) -> dict[int, np.ndarray]:
    """Per robot: rows (run clock [ns] of the bridge's own stamp, v, w)."""
    out: dict[int, list] = {}
    for topic, _type, _wall, msg in read_messages(path):
        if topic.startswith('/robot_') and topic.endswith('/cmd_vel'):
            robot = int(topic.split('/')[1].split('_')[1])
            row = (_ns(msg.header.stamp) - epoch_ns, msg.twist.linear.x, msg.twist.angular.z)
            out.setdefault(robot, []).append(row)
    return {k: np.array(sorted(v)) for k, v in out.items()}


def _forces(path) -> np.ndarray:
    rows = [(_ns(msg.header.stamp), np.linalg.norm([msg.wrench.force.x, msg.wrench.force.y]))
            for _t, _ty, _w, msg in read_messages(path, {topics.OPERATOR_FORCE})]
    return np.array(sorted(rows))


def _check_stopped_between(out, stops: list[tuple[int, int]], moved: bool = True) -> None:
    """From the bag: for each (e-stop, resume) on the run clock [ns], every robot's command
    and the master's force become zero after the e-stop (once it reached them) and stay zero
    until the resume, with commands still coming; and they moved before it."""
    path = out / 'run.mcap'
    epoch = int(read_metadata(path)['run']['clock_epoch_ns'])
    # a force or command stamped with the period a resume falls in may already be on:
    # each window ends one period before the resume's request
    stops = [(stop, resume - PERIOD_NS) for stop, resume in stops]
    commands, forces = _commands(path, epoch), _forces(path)
    assert sorted(commands) == [1, 2, 3, 4]
    for stop, resume in stops:
        for robot, rows in commands.items():
            t, moving = rows[:, 0], (rows[:, 1] != 0) | (rows[:, 2] != 0)
            window = (t >= stop) & (t < resume)
            zero = np.flatnonzero(window & ~moving)
            assert zero.size, (robot, 'no stop command after the e-stop')
            held = window & (t >= t[zero[0]])
            assert held.sum() >= 5 and not moving[held].any(), (robot, rows[held][:5])
        if not len(forces):  # the master sent nothing at all (no /clock from the network)
            assert not moved, 'no operator force in the record'
            continue
        t, f = forces[:, 0], forces[:, 1]
        before = (t < stop) & (t >= stop - SECOND)
        assert not moved or f[before].max() > 0.4, 'the master did not push before the e-stop'
        window = (t >= stop) & (t < resume)
        zero = np.flatnonzero(window & (f == 0))
        if zero.size:
            assert not f[window & (t >= t[zero[0]])].any(), 'force left on'
        else:  # the master sent nothing more (a dead network stops its /clock) but the one
            # force on its way before the stop reached it, if that
            assert window.sum() <= 1, ('force left on', forces[window][:5])


def _metrics(out) -> dict:
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['complete'] and metrics['safety']['watchdog']
    return metrics


def test_a_dropout_stops_every_robot_naming_it_and_a_resume_needs_its_pose_again(tmp_path):
    """A 1 s dropout of robot 2: the first e-stop is pose_stale naming slave 2 and nothing
    else; a hostile false clears nothing; resumed after its poses are back. Then an 8 s
    dropout of robot 3: a resume during it is refused naming slave 3, one after it granted."""
    out = tmp_path / 'dropout'
    run = Driven(out)
    try:
        run.started()
        run.settle()
        first, start, end = run.fault(2, 'dropout', 1.0)
        run.hostile.publish(Bool(data=False))  # a second publisher: clears nothing
        run.spin_until(lambda: run.run_clock() >= end + SECOND, 'robot 2 back in view')
        assert run.status[-1].stopped and run.status[-1].resumes == len(run.early)
        resumed_a = run.resume_after_dropout(2)
        run.spin_until(lambda: not run.status[-1].stopped, 'the resume in the status')
        run.settle()  # the swarm moves again
        second, start, end = run.fault(3, 'dropout', 8.0)
        answer, _, answered = run.call(topics.SAFETY_RESUME)
        assert answered < end, 'the refused resume came after the dropout: cannot tell'
        assert not answer.success and 3 in _stale_named(answer.message), answer
        run.spin_until(lambda: run.run_clock() >= end + SECOND, 'robot 3 back in view')
        resumed_b = run.resume_after_dropout(3)
        stops = [(int(first.stopped_at * SECOND), resumed_a),
                 (int(second.stopped_at * SECOND), resumed_b)]
        run.spin_until(lambda: not run.status[-1].stopped, 'the resume in the status')
        resumes = run.status[-1].resumes
        assert resumes == 2 + len(run.early), run.status[-1]
    finally:
        code = run.end()
    assert code == 0, run.session.output()[-3000:]
    events = _metrics(out)['safety']['events']
    estops = [e for e in events if e['event'] == 'estop']
    assert len(estops) == 2 + len(run.early), events
    faults = [e for e in estops if e['sim_time'] in (first.stopped_at, second.stopped_at)]
    assert [(e['rule'], k in e['slaves']) for e, k in zip(faults, (2, 3))] == \
        [('pose_stale', True)] * 2, events
    assert sum(e['event'] == 'resume' for e in events) == resumes
    _check_stopped_between(out, stops)
    _check_stopped_between(out, run.early, moved=False)


def test_a_nan_pose_stops_every_robot_naming_it(tmp_path):
    """Robot 3's motion capture reports NaN for 1 s: its bridge drops the poses (non-finite),
    so the watchdog sees its state stop: the first e-stop is pose_stale naming slave 3."""
    out = tmp_path / 'nan'
    run = Driven(out)
    try:
        run.started()
        run.settle()
        first, start, end = run.fault(3, 'nan', 1.0)
        run.after(2.0)
        assert run.status[-1].stopped  # latched: no resume asked
        stop = int(first.stopped_at * SECOND)
    finally:
        code = run.end()
    assert code == 0, run.session.output()[-3000:]
    metrics = _metrics(out)
    estops = [e for e in metrics['safety']['events'] if e['event'] == 'estop']
    fault = estops[len(run.early)]
    assert (fault['rule'], 3 in fault['slaves']) == ('pose_stale', True), estops
    assert metrics['safety']['stopped_at_end']
    _check_stopped_between(out, [(stop, 2**62)])
    _check_stopped_between(out, run.early, moved=False)


def test_a_margin_below_the_stop_threshold_stops_every_robot_naming_its_links(tmp_path):
    """``--margin-stop 0.52``: links 1-2 and 1-3 start 0.45 m long in the radius of 0.9 m
    (the look-ahead points' r - 2d), a margin of 0.5 r, below it as soon as the links come;
    link 2-4 (0.4 m, a margin of 0.56 r) is not. The first e-stop is ``margin`` naming
    slaves 1, 2, 3 and those two links; pushing at f_bar then moves nothing, and a resume is
    refused."""
    out = tmp_path / 'margin'
    run = Driven(out, '--margin-stop', '0.52')
    try:
        run.started()
        first = run.stopped()
        assert (first.rule, list(first.slaves), first.trips) == ('margin', [1, 2, 3], 1), first
        assert 'tree links 1-2, 1-3 within 0.52 r of r' in first.reason, first.reason
        run.after(2.0)
        answer, _, _ = run.call(topics.SAFETY_RESUME)
        assert not answer.success and 'within 0.52 r of r' in answer.message, answer
        stop = int(first.stopped_at * SECOND)
    finally:
        code = run.end()
    assert code == 0, run.session.output()[-3000:]
    metrics = _metrics(out)
    estops = [e for e in metrics['safety']['events'] if e['event'] == 'estop']
    assert (estops[0]['rule'], estops[0]['slaves']) == ('margin', [1, 2, 3])
    assert metrics['safety']['stopped_at_end']
    _check_stopped_between(out, [(stop, 2**62)], moved=False)


def _child(parent: int, word: str) -> int:
    """The pid of the run's process (a descendant of ``parent``) whose command line has
    ``word``."""
    found = []
    for pid, cmdline, _state in processes():
        ancestor = pid
        try:
            while ancestor > 1 and ancestor != parent:
                stat = (Path('/proc') / str(ancestor) / 'stat').read_text()
                ancestor = int(stat.rsplit(')', 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if ancestor == parent and word in cmdline:
            found.append(pid)
    assert len(found) == 1, (word, found)
    return found[0]


@pytest.mark.parametrize('word, rule, slaves', [
    ('slaves 3-4', 'process_ended', [3, 4]),
    ('swarm_network', 'process_ended', []),
])
def test_a_killed_process_stops_every_robot_before_the_run_ends(tmp_path, word, rule, slaves):
    """SIGKILL to a slave process (slaves 3 and 4) or to the network while the swarm is
    pushed: the runner tells the watchdog, whose first e-stop names the process (and its
    slaves); every robot's command is zero from then on, and the record and metrics.json
    are written (the run ends with the node's death: exit 1)."""
    out = tmp_path / 'killed'
    run = Driven(out)
    try:
        run.started()
        run.settle()
        before = run.trips()
        os.kill(_child(run.session.proc.pid, word), signal.SIGKILL)
        killed = run.run_clock()
        run.session.probe.spin_until(lambda: run.session.proc.poll() is not None, 180,
                                     'the run to end after the kill')
        code = run.session.proc.returncode
        stops = [m for m in run.status if m.stopped and m.trips > before]
        assert stops, 'no e-stop reached the probe before the run ended'
        first = stops[0]
        assert (first.rule, list(first.slaves), first.trips) == (rule, slaves, before + 1), \
            first
        assert first.stopped_at * SECOND >= killed - SECOND // 2
    finally:
        run.end()
    assert code == 1, run.session.output()[-3000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['safety']['watchdog'] and 'died' in metrics['end_reason']
    estops = [e for e in metrics['safety']['events'] if e['event'] == 'estop']
    assert (estops[len(run.early)]['rule'], estops[len(run.early)]['slaves']) == \
        (rule, slaves), estops
    # the robots' commands are the claim; the master's force is checked where there is one
    # (one run on a loaded machine recorded none at all when the network was killed)
    _check_stopped_between(out, [(int(first.stopped_at * SECOND), 2**62)],
                           moved=word != 'swarm_network')
    _check_stopped_between(out, run.early, moved=False)

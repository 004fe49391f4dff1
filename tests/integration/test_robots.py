"""The hardware path end to end on emulated robots: ``experiment --plant emulated --drive
twist`` starts the emulated differential-drive robots and motion capture (noise, 20 ms
latency, 2 % dropouts: the emulator's defaults), the robot bridges, the network, the slaves
and the master bridge; an operator's twist at f_bar moves the swarm along the command and
every centre-to-centre link stays below r by the emulator's ground truth."""

from __future__ import annotations

import json
import os
import signal
import subprocess

from geometry_msgs.msg import PoseArray, TwistStamped
import numpy as np
import pytest
from std_srvs.srv import Trigger
from swarm_bringup.bag import read_messages, read_metadata
from swarm_bringup.rundata import load_recorded_run
from swarm_ros_common import LATCHED_QOS
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import SafetyStatus

from .harness import executable, fresh_domain_id, ROOT, ros_environment
from .test_drive import SECOND, Session

UNICYCLES = ROOT / 'config' / 'scenarios' / 'unicycles.yaml'
GROUND_TRUTH = 'emulator/ground_truth'


def stamp_of(msg) -> int:
    return msg.header.stamp.sec * SECOND + msg.header.stamp.nanosec


def _ground_truth(path) -> tuple[np.ndarray, np.ndarray]:
    t, centres = [], []
    for _topic, _type, _wall, msg in read_messages(path, {GROUND_TRUTH}):
        t.append(msg.header.stamp.sec * SECOND + msg.header.stamp.nanosec)
        centres.append([(p.position.x, p.position.y) for p in msg.poses])
    return np.array(t, dtype=np.int64), np.array(centres)


def test_a_driven_session_on_emulated_unicycles_follows_and_keeps_every_body_link(tmp_path):
    out = tmp_path / 'emulated'
    session = Session(out, 'twist', '--plant', 'emulated', scenario=UNICYCLES)
    truth = session.probe.subscribe(GROUND_TRUTH, PoseArray)
    commands = session.probe.subscribe('robot_1/cmd_vel', TwistStamped)
    command = session.probe.publisher(topics.OPERATOR_COMMAND, TwistStamped)
    push = TwistStamped()
    push.twist.linear.x = 0.2  # 5 N per m/s: f = 1 N = f_bar along +x
    status: list[SafetyStatus] = []
    session.probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, status.append,
                                           LATCHED_QOS)
    resume = session.probe.node.create_client(Trigger, topics.SAFETY_RESUME)
    asked: list = []

    def drive() -> None:
        """Push; a stop on a late pose at start-up (a starved machine, docs/safety.md) is
        resumed as an operator would; any other stop fails the test."""
        command.publish(push)
        if status and status[-1].stopped:
            assert status[-1].rule == 'pose_stale', status[-1]
            if (not asked or asked[-1].done()) and resume.service_is_ready():
                asked.append(resume.call_async(Trigger.Request()))
    try:
        session.spin_until(lambda: len(truth) > 0 and len(commands) > 0 and status, 180.0,
                           "the emulator's ground truth, the bridges' commands and the "
                           "watchdog's status")
        pushed = session.drive_for(5.0, drive, timeout=180.0)
        session.wait(1.0, timeout=60.0)
    finally:
        code = session.end(signal.SIGINT)
    assert code == 0, session.output()[-3000:]
    meta = read_metadata(out / 'run.mcap')['run']
    assert (meta['plant'], meta['drive'], meta['clock_mode']) == ('emulated', 'twist',
                                                                  'realtime')
    scenario, design, _data = load_recorded_run(out / 'run.mcap')
    assert design.compute_delay_steps >= 2  # motion capture and command: an input delay
    t, centres = _ground_truth(out / 'run.mcap')
    assert len(t) > 100
    # every centre-to-centre tree link below r, at every ground-truth sample of the run
    lengths = np.array([scenario.tree.link_lengths(c) for c in centres])
    assert lengths.max() < scenario.comm_radius == 1.0, lengths.max()
    # moved along the command while pushed
    start, end = np.searchsorted(t, pushed[0]), np.searchsorted(t, pushed[1]) - 1
    moved = centres[end].mean(axis=0) - centres[start].mean(axis=0)
    assert moved[0] > 0.1 and moved[0] > 3 * abs(moved[1]), moved
    metrics = json.loads((out / 'metrics.json').read_text())
    plant = metrics['plant']
    assert plant['plant'] == 'emulated' and plant['ground_truth']['links_kept']
    assert plant['ground_truth']['min_margin'] == pytest.approx(1.0 - lengths.max(), abs=0.02)
    assert metrics['complete'] and 'ended by the operator' in metrics['end_reason']


def test_a_scripted_emulated_run_ends_at_its_duration_with_the_scene_recorded(tmp_path):
    """Not driven: the run plays the scenario's profile and ends by itself ``--duration``
    after the start signal (the recorder opens it once every known topic has a publisher;
    the network draws ``/world/markers`` like the simulator, so nothing is left waiting)."""
    out = tmp_path / 'scripted'
    domain = fresh_domain_id()
    duration = 3.0
    proc = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), str(UNICYCLES), '--plant', 'emulated',
         '--duration', repr(duration), '--no-plots', '--out', str(out), '--domain-id',
         str(domain)],
        env=ros_environment(domain, dict(os.environ)), capture_output=True, text=True,
        timeout=400)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['complete'], metrics['end_reason']
    # the figures count from the start signal, as a simulated run's (the run clock counts
    # from the nodes' start): the run window is recorded; the run ends at its duration
    window = read_metadata(out / 'run.mcap')['run_window']
    assert int(window['start_ns']) > 0
    assert int(window['end_ns']) - int(window['start_ns']) == round(duration * SECOND)
    assert duration / 2 < metrics['sim_time'] <= duration, metrics['sim_time']
    assert f'{metrics["sim_time"]:.2f} s simulated' in proc.stdout
    assert all(0.0 <= r['sim_time'] <= duration for r in metrics['neighbour_reports']), \
        metrics['neighbour_reports']
    assert metrics['neighbour_reports_left_out'] >= 0
    # the watchdog counts the duration from the start too, so it judged the run and let the
    # profile (1 N along x until 10 s) push after the start, never before
    assert metrics['safety']['watchdog'], metrics['safety']
    start = int(window['start_ns'])
    forces = [(stamp_of(m), m.wrench.force.x) for _t, _ty, _w, m in
              read_messages(out / 'run.mcap', {topics.OPERATOR_FORCE})]
    assert all(f == 0.0 for t, f in forces if t < start), [x for x in forces if x[0] < start]
    assert any(f > 0.0 for t, f in forces if t >= start), forces[-5:]
    markers = list(read_messages(out / 'run.mcap', {topics.WORLD_MARKERS}))
    assert markers, 'no /world/markers in the bag'
    spheres = [m for m in markers[-1][3].markers if m.ns == 'slaves']
    assert len(spheres) == 4 and all(np.isfinite(m.pose.position.x) for m in spheres)

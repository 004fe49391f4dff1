"""The live view: a Foxglove WebSocket client connects to a running experiment, gets the
advertised channels and decodes the scene, the link margins and V_p against its bound; the
layout matches them."""

from __future__ import annotations

import json
import signal
import socket
import struct
import time
from types import SimpleNamespace

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from swarm_bringup.recorded_topics import known_topics
from swarm_bringup.layout import layout_json
from swarm_bringup.live_view import energy_sample, ENERGY_TOPIC, live_topics
from swarm_teleop_core import topics
from swarm_teleop_core.design import load_design_file
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_interfaces.msg import TreeLinks
from visualization_msgs.msg import MarkerArray
from websockets.sync.client import connect

from .harness import DEFAULT_SCENARIO, ROOT, start_runner, wait_for_progress

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01  # binary opcode of a message on a subscription


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _connect(port: int, deadline: float):
    while True:
        try:
            return connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                           open_timeout=5)
        except OSError:
            if time.monotonic() > deadline:
                raise AssertionError(f'no live view on port {port}') from None
            time.sleep(0.2)


def test_a_foxglove_client_sees_the_scene_and_the_links_of_a_running_experiment(tmp_path):
    port = _free_port()
    # in a swarm namespace: the channels carry the names the bag has
    ns = '/fleet_a'
    proc = start_runner(tmp_path, DEFAULT_SCENARIO, '--duration', '60', '--live', str(port),
                        '--namespace', ns)
    scenario = load_scenario(DEFAULT_SCENARIO)
    markers_topic, links_topic, energy_topic = (
        topics.resolve(ns, name) for name in (topics.WORLD_MARKERS, topics.WORLD_LINKS,
                                              ENERGY_TOPIC))
    try:
        wait_for_progress(tmp_path, 0.5, proc)
        deadline = time.monotonic() + 60
        with _connect(port, deadline) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels = {}
            while not {markers_topic, links_topic, energy_topic} <= set(channels):
                message = ws.recv(timeout=30)
                if isinstance(message, str) and json.loads(message).get('op') == 'advertise':
                    for channel in json.loads(message)['channels']:
                        channels[channel['topic']] = channel
            assert set(channels) == {topics.resolve(ns, name) for name in
                                     [*live_topics(scenario), ENERGY_TOPIC]}
            markers = channels[markers_topic]
            assert (markers['encoding'], markers['schemaName'], markers['schemaEncoding']) == \
                ('cdr', 'visualization_msgs/msg/MarkerArray', 'ros2msg')
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': 1, 'channelId': markers['id']},
                {'id': 2, 'channelId': channels[links_topic]['id']},
                {'id': 3, 'channelId': channels[energy_topic]['id']}]}))
            got = {}
            while len(got) < 3:
                message = ws.recv(timeout=30)
                if isinstance(message, bytes) and message[0] == MESSAGE_DATA:
                    subscription, _log_time = struct.unpack_from('<IQ', message, 1)
                    got.setdefault(subscription, message[13:])
        scene = deserialize_message(got[1], MarkerArray)
        by_ns = {}
        for marker in scene.markers:
            by_ns.setdefault(marker.ns, []).append(marker)
        assert len(by_ns['slaves']) == len(by_ns['radius']) == scenario.n_slaves
        assert sorted(m.text for m in by_ns['ids']) == [str(i) for i in range(1, 7)]
        ring = by_ns['radius'][0].points
        centre = by_ns['slaves'][0].pose.position
        assert abs(((ring[5].x - centre.x) ** 2 + (ring[5].y - centre.y) ** 2) ** 0.5
                   - scenario.radius) < 1e-9
        assert len(by_ns['links'][0].points) == 2 * len(scenario.tree.edges)
        links = deserialize_message(got[2], TreeLinks)
        assert [(i - 1, j - 1) for i, j in zip(links.slave_i, links.slave_j)] == \
            list(scenario.tree.edges)
        assert links.header.frame_id == 'world' and links.header.stamp.sec >= 0
        lengths = np.array(links.length)
        assert np.allclose(np.array(links.margin), scenario.radius - lengths)
        energy = json.loads(got[3])
        design = load_design_file(str(tmp_path / 'design.json'))
        assert energy['V_p_bound'] == pytest.approx(design.Vp0 + design.Delta)
        assert 0.0 < energy['V_p'] <= energy['V_p_bound'] and energy['bound_held']
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    assert proc.returncode == 130  # interrupted: the run still ends cleanly with its bag
    assert (tmp_path / 'run.mcap').stat().st_size > 0
    # a client subscribing and leaving is handled without errors (the SDK's listener calls)
    view_log = (tmp_path / 'logs' / 'live_view.log').read_text()
    assert 'Callback failed' not in view_log and 'AttributeError' not in view_log, view_log
    assert json.loads((tmp_path / 'foxglove_layout.json').read_text()) == \
        json.loads(layout_json(scenario, ns))


def test_the_layout_reads_only_topics_that_are_recorded_and_served_live():
    scenario = load_scenario(DEFAULT_SCENARIO)
    committed = (ROOT / 'config' / 'foxglove' / 'default_layout.json').read_text()
    assert json.loads(committed) == json.loads(layout_json(scenario))  # regenerated, not stale
    text = json.dumps(json.loads(committed))
    used = {topic for topic in known_topics(scenario)
            if f'"{topics.resolve(topics.ROOT, topic)}' in text}
    assert topics.WORLD_MARKERS in used and topics.WORLD_LINKS in used
    assert used <= set(live_topics(scenario)) and used <= set(known_topics(scenario))
    assert all(topics.controller_state(i) in used for i in range(1, 7))


def test_a_client_twist_reaches_ros_and_a_malformed_one_does_not(system):
    """Foxglove's Teleop panel path: the client advertises /cmd_vel (geometry_msgs/msg/Twist,
    JSON) and publishes; live_view publishes it to ROS, where the master bridge in twist mode
    reads it."""
    from geometry_msgs.msg import Twist
    port = _free_port()
    received = system.probe.subscribe('/cmd_vel', Twist)
    system.start('live_view', 'swarm_bringup', 'live_view',
                 scenario_file=str(DEFAULT_SCENARIO), port=port)
    deadline = time.monotonic() + 60
    with _connect(port, deadline) as ws:
        info = json.loads(ws.recv(timeout=30))
        assert info['op'] == 'serverInfo' and 'clientPublish' in info['capabilities']
        ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': 7, 'topic': '/cmd_vel', 'encoding': 'json',
             'schemaName': 'geometry_msgs/msg/Twist'}]}))
        good = json.dumps({'linear': {'x': 0.4, 'y': -0.1, 'z': 0.0},
                           'angular': {'x': 0.0, 'y': 0.0, 'z': 0.2}}).encode()
        bad = b'{"linear": {"x": "fast"}}'

        def send(payload: bytes) -> None:
            ws.send(struct.pack('<BI', MESSAGE_DATA, 7) + payload)
        sent = [0.0]

        def resend_until_heard() -> bool:  # discovery of the probe may take a moment
            if not received and time.monotonic() - sent[0] > 0.2:
                send(bad)
                send(good)
                sent[0] = time.monotonic()
            return bool(received)
        system.probe.spin_until(resend_until_heard, 30, 'the client twist on /cmd_vel',
                                system.group)
    first = received[0]  # the malformed one was dropped, not turned into zeros
    assert (first.linear.x, first.linear.y, first.angular.z) == (0.4, -0.1, 0.2)
    assert all(m.linear.x == 0.4 for m in received)


def test_the_live_energy_is_the_sum_of_psi_over_the_links_and_null_once_a_link_is_at_r():
    """V_p = sum psi(d) = sum P d^2 / (r^2 - d^2 + Q), eq. (2)-(3), by hand for two links."""
    design = SimpleNamespace(P=2.0, Q=0.5, Vp0=0.1, Delta=0.4)
    links = TreeLinks(slave_i=[1, 2], slave_j=[2, 3], length=[0.5, 1.0], margin=[1.0, 0.5])
    links.header.stamp.sec, links.header.stamp.nanosec = 3, 500_000_000
    sample = energy_sample(links, design, radius=1.5)
    by_hand = 2.0 * 0.25 / (2.25 - 0.25 + 0.5) + 2.0 * 1.0 / (2.25 - 1.0 + 0.5)
    assert sample['V_p'] == pytest.approx(by_hand)
    assert sample['V_p_bound'] == pytest.approx(0.5) and sample['sim_time'] == 3.5
    assert sample['psi_max'] == pytest.approx(2.0 * 2.25 / 0.5)
    assert sample['bound_held'] is (by_hand <= 0.5)
    links.length, links.margin = [0.5, 1.5], [1.0, 0.0]
    broken = energy_sample(links, design, radius=1.5)
    assert broken['V_p'] is None and broken['bound_held'] is False

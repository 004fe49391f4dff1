"""Relative topic names under a swarm namespace (``topics``), and what follows them: the bag
reader, the Foxglove layout and the runner's ``--namespace``."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import given, strategies as st
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from swarm_bringup import experiment
from swarm_bringup.cli import build_parser
from swarm_bringup.recorded_topics import known_topics
from swarm_bringup.runconfig import RunConfig
from swarm_bringup.session import run_metadata
from swarm_bringup.bag import BagWriter
from swarm_bringup.rundata import load_bag, recorded_namespace, RunData
from swarm_ros_common.ports import slave_ports
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario

from rclpy.serialization import serialize_message

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
tokens = st.from_regex(r'[A-Za-z_][A-Za-z0-9_]{0,8}', fullmatch=True)


def test_in_the_root_namespace_every_name_is_what_it_was() -> None:
    known = known_topics(DEFAULT)
    resolved = {topics.resolve(topics.ROOT, name) for name in known}
    for name in ('/clock', '/operator/force', '/operator/feedback', '/world/links',
                 '/world/status', '/world/markers', '/rosout', '/slave_1/odom',
                 '/slave_1/cmd_force', '/slave_1/controller_state',
                 '/slave_1/neighbours/slave_2/pose', '/slave_2/neighbours/slave_1/pose'):
        assert name in resolved
    assert all(name.startswith('/') for name in resolved)
    assert [topics.resolve('/', n) for n in (topics.OPERATOR_COMMAND, topics.OPERATOR_JOY,
                                             topics.MASTER_WRENCH_INPUT, topics.WORLD_START,
                                             topics.WORLD_DEAD_SLAVES)] == \
        ['/cmd_vel', '/joy', '/master/wrench_input', '/world/start', '/world/dead_slaves']


def test_every_swarm_name_is_relative_but_the_log() -> None:
    names = set(known_topics(DEFAULT)) - {topics.ROSOUT}
    names |= {p.relay_topic(2) for p in slave_ports(DEFAULT)}
    assert names and not [n for n in names if n.startswith('/')]


@pytest.mark.parametrize('text, expected', [
    ('', '/'), ('/', '/'), ('fleet_a', '/fleet_a'), ('/fleet_a', '/fleet_a'),
    ('/site_2/fleet_a', '/site_2/fleet_a'), (' /_x9 ', '/_x9')])
def test_legal_namespaces_are_made_absolute(text: str, expected: str) -> None:
    assert topics.namespace(text) == expected


@pytest.mark.parametrize('text, why', [
    ('/fleet_a/', 'ends with'), ('//fleet', 'empty part'), ('/a//b', 'empty part'),
    ('/2fleet', "'2fleet'"), ('/fleet-a', "'fleet-a'"), ('/~', "'~'"), ('/a b', "'a b'"),
    ('/{node}', "'{node}'"), ('/' + 'x' * 250, 'longer than')])
def test_illegal_namespaces_say_why(text: str, why: str) -> None:
    with pytest.raises(ValueError, match=why.replace('{', r'\{').replace('}', r'\}')):
        topics.namespace(text)


@given(st.lists(tokens, min_size=0, max_size=3), st.lists(tokens, min_size=1, max_size=4))
def test_relative_undoes_resolve(ns_parts: list[str], name_parts: list[str]) -> None:
    ns = topics.namespace('/'.join(ns_parts))
    name = '/'.join(name_parts)
    full = topics.resolve(ns, name)
    assert full.startswith(ns) and full.endswith('/' + name)
    assert topics.relative(ns, full) == name
    assert topics.resolve(ns, full) == full  # absolute names are kept


def test_names_outside_the_namespace_are_not_its_own() -> None:
    assert topics.relative('/fleet_a', '/fleet_b/world/links') is None
    assert topics.relative('/fleet_a', '/fleet_ab/world/links') is None
    assert topics.relative('/fleet_a', '/fleet_a') is None
    assert topics.relative('/fleet_a', '/rosout') is None
    assert topics.relative('/', '/rosout') == 'rosout'


def test_namespace_arguments_place_the_node_and_its_clock() -> None:
    assert topics.namespace_arguments('/') == ()
    assert topics.namespace_arguments('/fleet_a') == (
        '-r', '__ns:=/fleet_a', '-r', '/clock:=/fleet_a/clock')
    assert topics.clock_remap('/a/b') == ('-r', '/clock:=/a/b/clock')


def _odom(t_ns: int, x: float) -> bytes:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.pose.pose.position.x = x
    return serialize_message(msg)


def test_a_namespaced_bag_reads_its_own_swarm_only(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / 'run.mcap')
    bag.add_metadata('run', {'namespace': '/fleet_a'})
    for ns, x in (('/fleet_a', 1.0), ('/fleet_b', 9.0), ('/', 7.0)):
        topic = topics.resolve(ns, topics.odom(1))
        bag.add_channel(topic, 'nav_msgs/msg/Odometry')
        bag.write(topic, _odom(20_000_000, x), 20_000_000, 1)
    bag.close()
    assert recorded_namespace(tmp_path / 'run.mcap') == '/fleet_a'
    data = load_bag(tmp_path / 'run.mcap', DEFAULT)
    assert data.positions[20_000_000][0, 0] == 1.0
    root = load_bag(tmp_path / 'run.mcap', DEFAULT, namespace='/')
    assert root.positions[20_000_000][0, 0] == 7.0


def test_bags_without_a_namespace_read_in_the_root(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / 'old.mcap')
    bag.add_metadata('run', {'controller': 'tree_connectivity'})
    bag.close()
    assert recorded_namespace(tmp_path / 'old.mcap') == '/'


def test_live_names_are_relative_and_absolute_ones_are_stripped() -> None:
    data = RunData(DEFAULT, namespace='/fleet_a')
    msg = Odometry()
    msg.header.stamp.nanosec = 5
    data.add(topics.odom(2), msg, 0)  # as the recorder hands it on
    msg.header.stamp.nanosec = 6
    data.add('/fleet_a/slave_3/odom', msg, 0)
    data.add('/fleet_b/slave_4/odom', msg, 0)  # another swarm's: ignored
    assert set(data.positions) == {5, 6}
    assert list(np.flatnonzero(np.isfinite(data.positions[6][:, 0]))) == [2]


def test_the_layout_reads_the_swarm_s_topics() -> None:
    from swarm_bringup.layout import layout_json
    text = layout_json(DEFAULT, '/fleet_a')
    paths = [s['value'] for s in _find(json.loads(text), 'value')]
    assert paths and all(p.startswith('/fleet_a/') for p in paths)
    assert '/fleet_a/world/markers' in text and '"/world/' not in text
    assert layout_json(DEFAULT) == layout_json(DEFAULT, '/')


def _find(tree, key: str) -> list[dict]:
    found = []
    if isinstance(tree, dict):
        if isinstance(tree.get(key), str) and '.' in tree[key]:
            found.append(tree)
        for value in tree.values():
            found += _find(value, key)
    elif isinstance(tree, list):
        for value in tree:
            found += _find(value, key)
    return found


@pytest.mark.parametrize('ns', ['/fleet_a/', 'fleet-a', '/9a'])
def test_the_runner_refuses_an_illegal_namespace(tmp_path: Path, capsys, ns: str) -> None:
    with pytest.raises(SystemExit) as ended:
        experiment.main([str(ROOT / 'config' / 'scenarios' / 'default.yaml'), '--out',
                         str(tmp_path / 'out'), '--namespace', ns])
    assert ended.value.code == 2
    err = capsys.readouterr().err
    assert '--namespace: not a ROS namespace' in err and 'Traceback' not in err
    assert not (tmp_path / 'out').exists()


def test_the_run_metadata_names_the_namespace(tmp_path: Path) -> None:
    from types import SimpleNamespace
    args = build_parser().parse_args([str(ROOT / 'config' / 'scenarios' / 'default.yaml'),
                                      '--out', str(tmp_path), '--drive', 'twist',
                                      '--duration', '2', '--namespace', 'fleet_a'])
    config = RunConfig.from_args(args, environ={'ROS_DOMAIN_ID': '42'})
    assert config.namespace == '/fleet_a'
    assert config.ros_arguments == ('-r', '__ns:=/fleet_a', '-r', '/clock:=/fleet_a/clock')
    design = SimpleNamespace(method='auto', relay_delay_steps=0, compute_delay_steps=0)
    meta = run_metadata(config, design)
    assert meta['namespace'] == '/fleet_a'
    assert meta['input_topic'] == '/fleet_a/cmd_vel'


def test_without_the_watchdog_the_recorder_waits_for_no_safety_topic():
    safety = {topics.SAFETY_ESTOP, topics.SAFETY_STATUS, topics.SAFETY_OPERATOR_SCALE}
    assert safety <= set(known_topics(DEFAULT))
    assert not safety & set(known_topics(DEFAULT, safety=False))

"""Bags read back the same whatever version wrote them: one written with this version's
messages (swarm_teleop_interfaces) and one with the conventions of earlier versions
(sensor_msgs/JointState as named floats, diagnostic_msgs/DiagnosticArray) give the same run
data. The bags are written here with BagWriter, without any node."""

from __future__ import annotations

from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from swarm_bringup.bag import BagWriter, message_definition, read_messages
from swarm_bringup.rundata import load_bag
from swarm_ros_common import codec, stamp
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario

DEFAULT_SCENARIO = Path(__file__).resolve().parents[2] / 'config' / 'scenarios' / 'default.yaml'
STEPS = 4
H_NS = 20_000_000


def _steps(scenario):
    """Per step: (t ns, positions, per slave its ControllerState, link lengths, status)."""
    rng = np.random.default_rng(3)
    for k in range(STEPS):
        t = k * H_NS
        x = scenario.positions + 0.01 * k
        states = []
        for i in range(scenario.n_slaves):
            neighbours = [j + 1 for j in scenario.tree.neighbours[i]]
            links = [(float(rng.uniform(0.1, 1.0)), 0) for _ in neighbours]
            if k == STEPS - 1:
                links[0] = (float('nan'), topics.NEIGHBOUR_LOST)
            states.append(codec.ControllerState(
                t=t / 1e9, K=10.0 + i + k, s_norm=0.1 * k, theta_norm=0.2 * k,
                force=np.array([0.5 * i, -0.5 * k]), neighbours=neighbours, links=links,
                slave_id=i + 1))
        lengths = scenario.tree.link_lengths(x)
        status = {name: 0.0 for name in codec.WORLD_STATUS_FIELDS}
        status.update(step=k, sim_time=t / 1e9, relays_dropped=2 * k, missed_steps=k,
                      latency_median_ms=float('nan'))
        yield t, x, states, lengths, status


def _odometry(t: int, i: int, x: np.ndarray) -> Odometry:
    msg = Odometry(child_frame_id=topics.slave_name(i + 1))
    msg.header.stamp, msg.header.frame_id = stamp(t), topics.WORLD_FRAME
    msg.pose.pose.position.x, msg.pose.pose.position.y = (float(v) for v in x[:2])
    return msg


def _old_controller_state(state: codec.ControllerState) -> JointState:
    """What slaves of earlier versions published: named floats in a JointState."""
    names = ['K', 's_norm', 'theta_norm', 'u_x', 'u_y']
    values = [state.K, state.s_norm, state.theta_norm, *state.force]
    for j, (length, status) in zip(state.neighbours, state.links):
        names += [f'length_{j}', f'status_{j}']
        values += [length, float(status)]
    msg = JointState(name=names, position=[float(v) for v in values])
    msg.header.stamp = stamp(round(state.t * 1e9))
    msg.header.frame_id = topics.slave_name(state.slave_id)
    return msg


def _old_links(edges, lengths, radius, t) -> JointState:
    msg = JointState(name=codec.link_names(edges), position=lengths.tolist(),
                     velocity=[0.0] * len(edges), effort=(radius - lengths).tolist())
    msg.header.stamp, msg.header.frame_id = stamp(t), topics.WORLD_FRAME
    return msg


def _old_status(values, t) -> DiagnosticArray:
    level, text = codec.world_status_level(values)
    entry = DiagnosticStatus(name='world_sim', hardware_id='swarm', message=text,
                             level=bytes([level]),
                             values=[KeyValue(key=name, value=repr(float(values[name])))
                                     for name in codec.WORLD_STATUS_FIELDS])
    msg = DiagnosticArray(status=[entry])
    msg.header.stamp, msg.header.frame_id = stamp(t), topics.WORLD_FRAME
    return msg


def _write_bag(path: Path, scenario, old: bool) -> None:
    s = scenario
    bag = BagWriter(path)
    joint_state, diagnostics = 'sensor_msgs/msg/JointState', codec.DIAGNOSTICS_TYPE
    types = {topics.WORLD_LINKS: joint_state if old else codec.LINKS_TYPE,
             topics.WORLD_STATUS: diagnostics if old else codec.STATUS_TYPE}
    for i in range(s.n_slaves):
        bag.add_channel(topics.odom(i + 1), 'nav_msgs/msg/Odometry')
        types[topics.controller_state(i + 1)] = joint_state if old else \
            codec.CONTROLLER_STATE_TYPE
    for topic, type_name in types.items():
        bag.add_channel(topic, type_name)
    for t, x, states, lengths, status in _steps(s):
        wall = 1_000_000_000_000 + t
        for i in range(s.n_slaves):
            bag.write(topics.odom(i + 1), serialize_message(_odometry(t, i, x[i])), t, wall)
            state = _old_controller_state(states[i]) if old else \
                codec.encode_controller_state(states[i], topics.slave_name(i + 1))
            bag.write(topics.controller_state(i + 1), serialize_message(state), t, wall)
        links = _old_links(s.tree.edges, lengths, s.radius, t) if old else \
            codec.encode_links(s.tree.edges, lengths, np.zeros(len(lengths)), s.radius, t)
        bag.write(topics.WORLD_LINKS, serialize_message(links), t, wall)
        report = _old_status(status, t) if old else codec.encode_world_status(status, t)
        bag.write(topics.WORLD_STATUS, serialize_message(report), t, wall)
    bag.close()


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    scenario = load_scenario(DEFAULT_SCENARIO)
    folder = tmp_path_factory.mktemp('bags')
    for name, old in (('old', True), ('new', False)):
        _write_bag(folder / f'{name}.mcap', scenario, old)
    return scenario, folder / 'old.mcap', folder / 'new.mcap'


def test_a_bag_of_this_version_holds_the_interface_types_with_their_definitions(bags):
    _scenario, _old, new = bags
    with open(new, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    schemas = {s.id: s for s in summary.schemas.values()}
    by_topic = {c.topic: schemas[c.schema_id] for c in summary.channels.values()}
    assert by_topic[topics.WORLD_LINKS].name == 'swarm_teleop_interfaces/msg/TreeLinks'
    assert by_topic[topics.WORLD_STATUS].name == 'swarm_teleop_interfaces/msg/WorldStatus'
    state = by_topic[topics.controller_state(1)]
    assert state.name == 'swarm_teleop_interfaces/msg/ControllerState'
    assert b'float64 gain' in state.data and b'MSG: std_msgs/Header' in state.data
    assert b'uint8 NEIGHBOUR_LOST = 2' in state.data


def test_every_interface_type_has_a_full_definition_for_viewers():
    for type_name in (codec.LINKS_TYPE, codec.STATUS_TYPE, codec.CONTROLLER_STATE_TYPE,
                      codec.RELAY_DROPPED_TYPE):
        text = message_definition(type_name)
        assert 'std_msgs/Header header' in text and 'MSG: builtin_interfaces/Time' in text


def test_an_old_convention_bag_and_a_new_one_give_the_same_run_data(bags):
    scenario, old_path, new_path = bags
    old, new = load_bag(old_path, scenario), load_bag(new_path, scenario)
    assert sorted(old.gains) == sorted(new.gains) == [k * H_NS for k in range(STEPS)]
    for t in old.gains:
        np.testing.assert_array_equal(old.gains[t], new.gains[t])
        np.testing.assert_array_equal(old.efforts[t], new.efforts[t])
    last = (STEPS - 1) * H_NS
    assert new.gains[last][0] == 10.0 + STEPS - 1  # K_1 at the last step
    # status: the same numbers (NaN where the world had none yet)
    assert set(old.last_status) == set(new.last_status) == set(codec.WORLD_STATUS_FIELDS)
    for name, value in new.last_status.items():
        assert value == old.last_status[name] or (np.isnan(value) and
                                                  np.isnan(old.last_status[name])), name
    assert new.last_status['relays_dropped'] == 2 * (STEPS - 1)
    # the newest links: length, margin, in range
    np.testing.assert_array_equal(old.last_links, new.last_links)
    x = scenario.positions + 0.01 * (STEPS - 1)
    np.testing.assert_allclose(new.last_links[:, 0], scenario.tree.link_lengths(x))
    # each slave's first neighbour was reported lost at the last step
    assert old.neighbour_reports == new.neighbour_reports
    assert len(new.neighbour_reports) == scenario.n_slaves
    assert all(r['status'] == 'lost' for r in new.neighbour_reports)


def test_the_bag_reader_gives_each_bag_its_own_types(bags):
    _scenario, old_path, new_path = bags
    old = {topic: type_name for topic, type_name, _, _ in read_messages(old_path)}
    new = {topic: type_name for topic, type_name, _, _ in read_messages(new_path)}
    assert old[topics.WORLD_LINKS] == 'sensor_msgs/msg/JointState'
    assert old[topics.WORLD_STATUS] == 'diagnostic_msgs/msg/DiagnosticArray'
    assert new[topics.WORLD_LINKS] == codec.LINKS_TYPE
    assert new[topics.controller_state(2)] == codec.CONTROLLER_STATE_TYPE


def test_the_worlds_held_ticks_come_from_its_diagnostics_and_only_from_its_own():
    """A realtime world's ``held_ticks`` travels as a /diagnostics key beside its status
    fields (a recorded WorldStatus keeps its layout); another node's entry of that name, or
    a world that never said, leaves it None."""
    from swarm_bringup.rundata import RunData
    scenario = load_scenario(DEFAULT_SCENARIO)
    values = {name: 0.0 for name in codec.WORLD_STATUS_FIELDS}
    status = codec.encode_world_status(values, 0)
    said = codec.world_diagnostics(status, {'held_ticks': 7})
    assert [kv.value for kv in said.status[0].values if kv.key == 'held_ticks'] == ['7']
    assert codec.decode_world_status(said)['held_ticks'] == 7.0
    other = DiagnosticArray(status=[DiagnosticStatus(
        name='safety_watchdog', values=[KeyValue(key='held_ticks', value='3')])])
    data = RunData(scenario)
    data.add('/diagnostics', codec.world_diagnostics(status), 0)
    data.add('/diagnostics', other, 0)
    assert data.held_ticks is None
    data.add('/diagnostics', said, 0)
    assert data.held_ticks == 7

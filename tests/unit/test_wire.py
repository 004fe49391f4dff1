"""The CDR bytes of the control loop and the monitoring messages are exactly rclpy's: templates
against ``deserialize_message``, reads against ``serialize_message``, for any frame ids and
values; the codec's encoders and decoders, for this version's messages and earlier bags'."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from hypothesis import given, settings, strategies as st
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from swarm_teleop_core.graph import Tree
from swarm_teleop_interfaces.msg import ControllerState as ControllerStateMsg, RelayDropped, \
    TreeLinks, WorldStatus

from swarm_ros_common import codec, wire

frames = st.text(alphabet='abcdefghijklmnopqrstuvwxyz_/0123456789', min_size=0, max_size=17)
stamps = st.integers(min_value=0, max_value=2**31 * 1_000_000_000 - 1)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
vectors = st.lists(finite, min_size=1, max_size=3).map(np.array)


@settings(max_examples=60, deadline=None)
@given(frames, frames, stamps, vectors, vectors)
def test_an_odometry_template_serializes_what_rclpy_would(frame, child, t, x, v):
    data = wire.odometry_template(frame, child).fill(t, x, v)
    msg = deserialize_message(data, Odometry)
    assert (msg.header.frame_id, msg.child_frame_id) == (frame, child)
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == t
    p, w = msg.pose.pose.position, msg.twist.twist.linear
    np.testing.assert_array_equal([p.x, p.y, p.z][:len(x)], x)
    np.testing.assert_array_equal([w.x, w.y, w.z][:len(v)], v)
    assert msg.pose.pose.orientation.w == 1.0 and [p.x, p.y, p.z][len(x):] == [0.0] * (3 - len(x))
    reference = Odometry()
    reference.header, reference.child_frame_id = msg.header, child
    reference.pose.pose, reference.twist.twist.linear = msg.pose.pose, msg.twist.twist.linear
    assert data == serialize_message(reference)  # byte for byte


@settings(max_examples=60, deadline=None)
@given(frames, frames, stamps, vectors, vectors)
def test_reading_an_odometry_gives_rclpys_fields(frame, child, t, x, v):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, child
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
    p, w = msg.pose.pose.position, msg.twist.twist.linear
    p.x, p.y, p.z = np.resize(x, 3)
    w.x, w.y, w.z = np.resize(v, 3)
    msg.pose.covariance = np.arange(36.0)  # fields between the two must be skipped
    stamp, got_child, position, velocity = wire.read_odometry(serialize_message(msg))
    assert (stamp, got_child) == (t, child)
    np.testing.assert_array_equal(position, np.resize(x, 3))
    np.testing.assert_array_equal(velocity, np.resize(v, 3))


@settings(max_examples=60, deadline=None)
@given(frames, stamps, vectors)
def test_poses_and_wrenches_round_trip(frame, t, x):
    pose = wire.pose_template(frame).fill(t, x)
    msg = deserialize_message(pose, PoseStamped)
    assert msg.header.frame_id == frame and msg.pose.orientation.w == 1.0
    got = wire.read_pose_stamped(pose)
    assert got[:2] == (t, frame)
    np.testing.assert_array_equal(got[2][:len(x)], x)
    wrench = wire.wrench_template(frame).fill(t, x)
    f = deserialize_message(wrench, WrenchStamped).wrench.force
    np.testing.assert_array_equal([f.x, f.y, f.z][:len(x)], x)
    assert wire.read_wrench_stamped(wrench)[:2] == (t, frame)
    assert wire.read_stamp(wrench) == t  # the recorder's stamp read without decoding


@given(stamps)
def test_the_clock_template_and_read(t):
    data = wire.clock_template().fill(t)
    c = deserialize_message(data, Clock).clock
    assert c.sec * 1_000_000_000 + c.nanosec == t == wire.read_stamp(data)


def test_a_template_is_reused_without_leaking_the_previous_values():
    template = wire.pose_template('world')
    first = template.fill(1, np.array([1.0, 2.0, 3.0]))
    second = template.fill(2, np.array([4.0]))
    assert wire.read_pose_stamped(first)[0] == 1  # the bytes handed out are a copy
    np.testing.assert_array_equal(wire.read_pose_stamped(second)[2], [4.0, 0.0, 0.0])


@pytest.mark.parametrize('data, reason', [
    (b'', 'not little-endian CDR'),
    (b'\x00\x00\x00\x00' + bytes(20), 'not little-endian CDR'),  # big-endian
    (b'\x00\x01\x00\x00' + bytes(8) + b'\xff\xff\x00\x00' + bytes(4), 'bad string length'),
])
def test_malformed_bytes_are_refused_with_a_reason(data, reason):
    with pytest.raises(wire.WireError, match=reason):
        wire.read_pose_stamped(data)


def test_a_truncated_message_is_refused():
    data = wire.odometry_template('world', 'slave_1').fill(5, np.ones(3), np.ones(3))
    with pytest.raises(wire.WireError, match='truncated'):
        wire.read_odometry(data[:60])


@st.composite
def trees_with_states(draw):
    """A random tree (each node k > 0 hangs from an earlier one), positions, velocities."""
    n = draw(st.integers(min_value=2, max_value=40))
    edges = tuple((draw(st.integers(0, k - 1)), k) for k in range(1, n))
    bounded = st.floats(-1e6, 1e6)
    states = st.lists(st.lists(bounded, min_size=2, max_size=2), min_size=n, max_size=n)
    return Tree(n, edges), np.array(draw(states)), np.array(draw(states))


@settings(max_examples=60, deadline=None)
@given(trees_with_states(), frames, stamps, st.floats(min_value=0.1, max_value=10.0))
def test_the_links_template_serializes_what_the_codec_would(tree_x_v, frame, t, radius):
    """/world/links as patched bytes decode to the TreeLinks codec.encode_links builds (fields
    compared: Fast CDR leaves alignment padding uninitialised, so bytes may differ there);
    decoding gives length, margin r - length, and in range exactly when below r."""
    tree, x, v = tree_x_v
    lengths, rates = tree.link_lengths(x), tree.link_rates(x, v)
    template = wire.links_template(list(tree.edges), radius, frame)
    data = template.fill(t, lengths, rates, radius - lengths)
    msg = deserialize_message(data, TreeLinks)
    assert msg == codec.encode_links(tree.edges, lengths, rates, radius, t, frame)
    assert len(data) == len(serialize_message(msg))
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == t
    assert [(i - 1, j - 1) for i, j in zip(msg.slave_i, msg.slave_j)] == list(tree.edges)
    assert msg.radius == radius
    rows = codec.decode_links(msg)
    np.testing.assert_array_equal(rows[:, 0], lengths)
    np.testing.assert_array_equal(rows[:, 2] == 1.0, lengths < radius)


def test_a_link_rate_is_the_derivative_of_its_length():
    """d|x_12|/dt by finite differences against x_12 . v_12 / |x_12|."""
    tree = Tree(3, ((0, 1), (1, 2)))
    x = np.array([[0.0, 0.0], [0.3, 0.4], [0.3, 0.4]])
    v = np.array([[1.0, -2.0], [0.5, 0.25], [0.0, 3.0]])
    dt = 1e-7
    numeric = (tree.link_lengths(x + dt * v) - tree.link_lengths(x - dt * v)) / (2 * dt)
    assert tree.link_rates(x, v)[0] == pytest.approx(numeric[0], rel=1e-6)
    assert tree.link_rates(x, v)[1] == 0.0  # coincident ends: no direction, rate 0


def test_the_world_status_warns_on_trouble_and_reads_as_a_diagnostic_too():
    values = {name: 0.0 for name in codec.WORLD_STATUS_FIELDS}
    values.update(step=12, sim_time=0.24, latency_median_ms=float('nan'))
    ok = deserialize_message(serialize_message(codec.encode_world_status(values, 240_000_000)),
                             WorldStatus)
    assert ok.header.stamp.nanosec == 240_000_000 and ok.header.frame_id == 'world'
    assert ok.level == WorldStatus.OK and ok.message == 'stepping' and ok.step == 12
    decoded = codec.decode_world_status(ok)
    assert decoded['step'] == 12 and decoded['sim_time'] == 0.24
    assert np.isnan(decoded['latency_median_ms'])
    assert set(decoded) == set(codec.WORLD_STATUS_FIELDS)
    # /diagnostics: the same fields as DiagnosticStatus key / values, the same level
    diagnostics = deserialize_message(serialize_message(codec.world_diagnostics(ok)),
                                      DiagnosticArray)
    assert diagnostics.header == ok.header
    assert diagnostics.status[0].name == 'world_sim'
    assert diagnostics.status[0].level == DiagnosticStatus.OK
    again = codec.decode_world_status(diagnostics)
    assert set(again) == set(decoded) and again['step'] == 12
    assert np.isnan(again['latency_median_ms'])
    values.update(late_steps=3, absent_slaves=1)
    warn = codec.encode_world_status(values, 0)
    assert warn.level == WorldStatus.WARN
    assert warn.message == '3 late steps, 1 absent slaves'
    assert codec.world_diagnostics(warn).status[0].level == DiagnosticStatus.WARN


def test_a_status_of_an_earlier_bag_still_decodes():
    """/world/status as a DiagnosticArray of key / values, as bags of earlier versions hold."""
    status = DiagnosticStatus(name='world_sim', level=DiagnosticStatus.WARN,
                              values=[KeyValue(key='step', value='7'),
                                      KeyValue(key='sim_time', value='0.14'),
                                      KeyValue(key='latency_p99_ms', value='nan'),
                                      KeyValue(key='missed_steps', value='not a number')])
    got = codec.decode_world_status(DiagnosticArray(status=[status]))
    assert (got['step'], got['sim_time']) == (7.0, 0.14)
    assert np.isnan(got['latency_p99_ms']) and np.isnan(got['missed_steps'])


def test_bags_recorded_before_the_headers_still_decode():
    """The labelled Float64MultiArray of earlier bags gives the same rows and fields."""
    old_links = Float64MultiArray(data=[0.5, 0.7, 1.0, 1.3, -0.1, 0.0])
    np.testing.assert_array_equal(codec.decode_links(old_links),
                                  [[0.5, 0.7, 1.0], [1.3, -0.1, 0.0]])
    old_status = Float64MultiArray(data=[7.0, 0.14])
    old_status.layout.dim = [MultiArrayDimension(label='step,sim_time', size=2, stride=2)]
    assert codec.decode_world_status(old_status) == {'step': 7.0, 'sim_time': 0.14}


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 99), st.lists(st.integers(1, 99), max_size=6, unique=True),
       st.sampled_from([2, 3]), st.integers(0, 10**15), st.floats(0.0, 1e6),
       st.floats(0.0, 1e3), st.floats(0.0, 1e3),
       st.lists(st.tuples(st.floats(0.0, 10.0), st.sampled_from([0, 1, 2])), min_size=6,
                max_size=6), frames)
def test_a_controller_state_template_decodes_to_the_step_it_was_filled_with(
        slave_id, neighbours, dim, t, K, s_norm, theta_norm, links, frame):
    """t up to 10^15 ns (11.6 days): ControllerState.t in float seconds is exact to the ns
    below 2^53 ns (104 days)."""
    links = [(float('nan'), 2) if status == 2 else (length, status)
             for length, status in links[:len(neighbours)]]
    state = codec.ControllerState(t=t / 1e9, K=K, s_norm=s_norm, theta_norm=theta_norm,
                                  force=np.arange(1.0, dim + 1.0), neighbours=neighbours,
                                  links=links, slave_id=slave_id)
    template = wire.controller_state_template(slave_id, neighbours, dim, frame)
    data = template.fill(t, K, s_norm, theta_norm, state.force,
                         [length for length, _ in links], [status for _, status in links])
    msg = deserialize_message(data, ControllerStateMsg)
    assert msg.header.frame_id == frame and msg.slave_id == slave_id and msg.gain == K
    got = codec.decode_controller_state(msg)
    assert (got.t, got.K, got.s_norm, got.theta_norm) == (t / 1e9, K, s_norm, theta_norm)
    assert got.neighbours == neighbours and list(got.force) == list(state.force)
    assert got.slave_id == slave_id
    assert [status for _, status in got.links] == [status for _, status in links]
    np.testing.assert_array_equal([length for length, _ in got.links],
                                  [length for length, _ in links])
    reference = codec.encode_controller_state(state, frame)
    assert reference.header == msg.header and len(serialize_message(reference)) == len(data)
    assert list(reference.neighbours) == list(msg.neighbours)
    assert list(reference.neighbour_status) == list(msg.neighbour_status)
    np.testing.assert_array_equal(reference.neighbour_distance, msg.neighbour_distance)


def test_a_template_refuses_values_that_do_not_fit_its_fields():
    template = wire.controller_state_template(1, [2, 3], 2, 'slave_1')
    with pytest.raises(wire.WireError, match='does not fit'):
        template.fill(0, 1.0, 0.0, 0.0, np.zeros(3), [0.0, 0.0], [0, 0])
    with pytest.raises(wire.WireError, match='does not fit'):
        template.fill(0, 1.0, 0.0, 0.0, [0.0, 0.0], [0.0, 0.0], [0, 300])


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 2**32 - 1), st.integers(1, 2**32 - 1), stamps, frames)
def test_a_relay_drop_notice_reads_as_rclpy_writes_it(receiver, sender, t, frame):
    data = wire.relay_dropped_template(receiver, sender, frame).fill(t)
    msg = deserialize_message(data, RelayDropped)
    assert msg == codec.encode_relay_dropped(receiver, sender, t, frame)
    assert wire.read_relay_dropped(data) == (t, sender, receiver)
    assert wire.read_relay_dropped(serialize_message(msg)) == (t, sender, receiver)
    with pytest.raises(wire.WireError):
        wire.read_relay_dropped(data[:len(data) - 4])


def test_a_controller_state_of_a_joint_state_bag_still_decodes():
    """/slave_K/controller_state as named floats in a JointState, as bags of earlier versions
    hold it."""
    old = JointState(name=['K', 's_norm', 'theta_norm', 'u_x', 'u_y', 'length_2', 'status_2',
                           'length_4', 'status_4'],
                     position=[12.0, 0.1, 0.2, 1.0, -1.0, 0.3, 0.0, float('nan'), 2.0])
    old.header.frame_id = 'slave_3'
    old.header.stamp.sec, old.header.stamp.nanosec = 1, 500_000_000
    got = codec.decode_controller_state(old)
    assert (got.t, got.K, got.s_norm, got.theta_norm) == (1.5, 12.0, 0.1, 0.2)
    assert got.slave_id == 3 and got.neighbours == [2, 4] and list(got.force) == [1.0, -1.0]
    assert got.links[0] == (0.3, 0) and np.isnan(got.links[1][0]) and got.links[1][1] == 2
    links = JointState(name=['1-2', '2-3'], position=[0.5, 1.3], effort=[0.7, -0.1])
    np.testing.assert_array_equal(codec.decode_links(links), [[0.5, 0.7, 1.0], [1.3, -0.1, 0.0]])


def test_a_controller_state_of_an_earlier_bag_still_decodes():
    old = Float64MultiArray(data=[0.5, 12.0, 0.1, 0.2, 1.0, -1.0, 0.3, 0.0, 0.4, 1.0])
    old.layout.dim = [
        MultiArrayDimension(label='t,K,s_norm,theta_norm,u_x,u_y', size=6, stride=10),
        MultiArrayDimension(label='neighbours:2,3;length,status', size=2, stride=2)]
    got = codec.decode_controller_state(old)
    assert (got.t, got.K, got.neighbours, got.links) == (0.5, 12.0, [2, 3],
                                                         [(0.3, 0), (0.4, 1)])
    assert list(got.force) == [1.0, -1.0]

"""Each slave's ports (``swarm_ros_common.ports``): point masses exactly as before, arms as
sensor_msgs/JointState, read and written as rclpy would."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings, strategies as st
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario

from swarm_ros_common import wire
from swarm_ros_common.ports import slave_ports

ROOT = Path(__file__).resolve().parents[2]
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(min_value=0, max_value=2**31 * 1_000_000_000 - 1)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.text(alphabet='ab_12', min_size=1, max_size=9), max_size=4), stamps,
       st.text(alphabet='slave_0123', max_size=9), st.data())
def test_reading_a_joint_state_gives_rclpys_fields(names, t, frame, data) -> None:
    arrays = [data.draw(st.lists(finite, min_size=0, max_size=4)) for _ in range(3)]
    msg = JointState(name=names, position=arrays[0], velocity=arrays[1], effort=arrays[2])
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
    stamp, got_frame, *got = wire.read_joint_state(serialize_message(msg))
    assert (stamp, got_frame) == (t, frame)
    for values, read in zip(arrays, got):
        np.testing.assert_array_equal(read, values)


def test_point_mass_ports_are_today_s_topics_and_bytes() -> None:
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
    port = slave_ports(s)[1]
    assert (port.state_topic, port.command_topic, port.relay_topic(1)) == \
        (topics.odom(2), topics.cmd_force(2), topics.relay(1, 2))
    x, v = np.array([0.5, -1.0]), np.array([0.1, 0.2])
    assert port.state_template().fill(7, x, v) == \
        wire.odometry_template(topics.WORLD_FRAME, 'slave_2').fill(7, x, v)
    assert port.command_template().fill(7, x) == wire.wrench_template('slave_2').fill(7, x)
    assert port.relay_template('world').fill(7, x) == wire.pose_template('world').fill(7, x)


def test_arm_ports_carry_joint_states_with_the_model_s_joint_names() -> None:
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'arms_3link.yaml')
    port = slave_ports(s)[2]
    assert port.state_topic == 'slave_3/joint_states'
    assert port.relay_topic(1) == 'slave_1/neighbours/slave_3/joint_states'
    assert port.command_topic == 'slave_3/joint_command'
    x, v, u = np.array([0.1, -0.2, 0.3]), np.array([1.0, 2.0, 3.0]), np.array([-1.0, 0, 2])
    state = deserialize_message(port.state_template().fill(5, x, v), JointState)
    assert list(state.name) == ['s3_joint1', 's3_joint2', 's3_joint3']
    assert state.header.frame_id == 'slave_3' and state.header.stamp.nanosec == 5
    assert list(state.position) == list(x) and list(state.velocity) == list(v)
    t, frame, got_x, got_v = port.read_state(port.state_template().fill(5, x, v))
    assert (t, frame) == (5, 'slave_3') and np.array_equal(got_x, x) and \
        np.array_equal(got_v, v)
    command = port.command_template().fill(9, u)
    assert list(deserialize_message(command, JointState).effort) == list(u)
    assert port.read_command(command)[:2] == (9, 'slave_3')
    relay = port.relay_template(topics.WORLD_FRAME).fill(4, x)
    t, frame, position = port.read_relay(relay)
    assert (t, frame) == (4, topics.WORLD_FRAME) and np.array_equal(position, x)
    # a short message reads as non-finite, which every caller rejects
    short = JointState(name=['a'], position=[1.0])
    assert np.isnan(port.read_relay(serialize_message(short))[2][1:]).all()

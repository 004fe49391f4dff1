"""How each slave's control-loop data travels, chosen by its model (``models/``).

- point masses (``PointMass``): own state nav_msgs/Odometry on ``/slave_K/odom``, neighbour
  relays geometry_msgs/PoseStamped, command geometry_msgs/WrenchStamped on
  ``/slave_K/cmd_force`` (as before, byte for byte);
- joint-space models (``planar_arm``): sensor_msgs/JointState everywhere, with the model's
  joint names: own state (position = joint angles, velocity = rates; frame ``slave_K``) on
  ``/slave_K/joint_states``, relays (position; frame ``world``) on
  ``/slave_K/neighbours/slave_J/joint_states``, and the command as efforts [N m] on
  ``/slave_K/joint_command`` (frame ``slave_K``, stamp = the state it was computed from, which
  the lockstep world matches to the step).

Topic names are relative (``slave_K/odom``): they resolve under the node's namespace, the
swarm's (``topics``).

Every reader returns the same tuple whatever the type, so the world and the slave node stay
one node each; the model adapts them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState
from swarm_teleop_core import topics

from . import wire


@dataclass(frozen=True)
class SlavePort:
    """One slave's topics, types, templates and readers (``slave_id`` 1-based)."""

    slave_id: int
    dim: int
    joint_names: tuple[str, ...] = ()  # empty: a point mass (Odometry / Pose / Wrench)

    @property
    def joint_space(self) -> bool:
        return bool(self.joint_names)

    @property
    def frame(self) -> str:
        return topics.slave_name(self.slave_id)

    # own state (world -> this slave) ---------------------------------------------------------
    @property
    def state_type(self) -> Any:
        return JointState if self.joint_space else Odometry

    @property
    def state_type_name(self) -> str:
        return 'sensor_msgs/msg/JointState' if self.joint_space else 'nav_msgs/msg/Odometry'

    @property
    def state_topic(self) -> str:
        return topics.joint_states(self.slave_id) if self.joint_space else \
            topics.odom(self.slave_id)

    def state_template(self) -> Any:
        """``fill(t, x, v)``."""
        if self.joint_space:
            return wire.JointStateTemplate(list(self.joint_names), self.frame,
                                           ('position', 'velocity'))
        return wire.odometry_template(topics.WORLD_FRAME, self.frame)

    def read_state(self, data: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
        """(stamp ns, whose state (Odometry child frame / JointState frame), x, v)."""
        if self.joint_space:
            t, frame, x, v, _ = wire.read_joint_state(data)
            return t, frame, self._sized(x), self._sized(v)
        return wire.read_odometry(data)

    # relays of this slave's position (world -> a neighbour) -------------------------------
    @property
    def relay_type(self) -> Any:
        return JointState if self.joint_space else PoseStamped

    @property
    def relay_type_name(self) -> str:
        return 'sensor_msgs/msg/JointState' if self.joint_space else \
            'geometry_msgs/msg/PoseStamped'

    def relay_topic(self, receiver_id: int) -> str:
        """The topic on which ``receiver_id`` gets this slave's position."""
        return topics.relay_joints(receiver_id, self.slave_id) if self.joint_space else \
            topics.relay(receiver_id, self.slave_id)

    def relay_template(self, frame_id: str) -> Any:
        """``fill(t, x)``."""
        if self.joint_space:
            return wire.JointStateTemplate(list(self.joint_names), frame_id, ('position',))
        return wire.pose_template(frame_id)

    def read_relay(self, data: bytes) -> tuple[int, str, np.ndarray]:
        """(stamp ns, frame_id, position)."""
        if self.joint_space:
            t, frame, x, _, _ = wire.read_joint_state(data)
            return t, frame, self._sized(x)
        return wire.read_pose_stamped(data)

    # command (this slave -> world) --------------------------------------------------------
    @property
    def command_type(self) -> Any:
        return JointState if self.joint_space else WrenchStamped

    @property
    def command_type_name(self) -> str:
        return 'sensor_msgs/msg/JointState' if self.joint_space else \
            'geometry_msgs/msg/WrenchStamped'

    @property
    def command_topic(self) -> str:
        return topics.joint_command(self.slave_id) if self.joint_space else \
            topics.cmd_force(self.slave_id)

    def command_template(self) -> Any:
        """``fill(t, u)``."""
        if self.joint_space:
            return wire.JointStateTemplate(list(self.joint_names), self.frame, ('effort',))
        return wire.wrench_template(self.frame)

    def read_command(self, data: bytes) -> tuple[int, str, np.ndarray]:
        """(stamp ns, frame_id, force or efforts)."""
        if self.joint_space:
            t, frame, _, _, effort = wire.read_joint_state(data)
            return t, frame, self._sized(effort)
        return wire.read_wrench_stamped(data)

    def _sized(self, values: np.ndarray) -> np.ndarray:
        """Exactly ``dim`` values (a short array is padded with NaN, which the callers reject
        as non-finite)."""
        out = np.full(self.dim, np.nan)
        out[:min(self.dim, len(values))] = values[:self.dim]
        return out


def slave_port(scenario: Any, slave_id: int) -> SlavePort:
    """The port of slave ``slave_id`` (1-based) of a scenario."""
    model = scenario.slave_models[slave_id - 1]
    names = tuple(model.joint_names(slave_id)) if model.joint_space else ()
    return SlavePort(slave_id, scenario.dim, names)


def slave_ports(scenario: Any) -> list[SlavePort]:
    """Every slave's port, slave 1 first."""
    return [slave_port(scenario, i + 1) for i in range(scenario.n_slaves)]

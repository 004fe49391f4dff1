"""How each slave's control-loop data travels: the port its model names (``model.port``,
``models/``), one class per kind in ``PORTS``.

- ``task_space`` (point masses, the unicycles' look-ahead points): own state
  nav_msgs/Odometry on ``/slave_K/odom``, neighbour relays geometry_msgs/PoseStamped, command
  geometry_msgs/WrenchStamped on ``/slave_K/cmd_force``;
- ``joint_space`` (``planar_arm``): sensor_msgs/JointState everywhere, with the model's
  joint names: own state (position = joint angles, velocity = rates; frame ``slave_K``) on
  ``/slave_K/joint_states``, relays (position; frame ``world``) on
  ``/slave_K/neighbours/slave_J/joint_states``, and the command as efforts [N m] on
  ``/slave_K/joint_command`` (frame ``slave_K``, stamp = the state it was computed from, which
  the lockstep world matches to the step).

Topic names are relative (``slave_K/odom``): they resolve under the node's namespace, the
swarm's (``topics``).

Every reader returns the same tuple whatever the type, so the world, the network, the robot
bridges and the slave node stay one node each; a new kind of port is one class here and its
name in ``PORTS``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState
from swarm_teleop_core import topics

from . import wire


@dataclass(frozen=True)
class SlavePort:
    """One slave's topics, types, templates and readers (``slave_id`` 1-based); the
    subclasses say what travels."""

    slave_id: int
    dim: int
    # the message types, their names, and the topic functions of ``topics``
    state_type: ClassVar[Any]
    state_type_name: ClassVar[str]
    relay_type: ClassVar[Any]
    relay_type_name: ClassVar[str]
    command_type: ClassVar[Any]
    command_type_name: ClassVar[str]

    @classmethod
    def of(cls, model: Any, slave_id: int, dim: int) -> SlavePort:
        """The port of ``model`` as slave ``slave_id``."""
        return cls(slave_id, dim)

    @property
    def frame(self) -> str:
        return topics.slave_name(self.slave_id)

    @property
    def state_topic(self) -> str:
        """Own state (world -> this slave)."""
        raise NotImplementedError

    def state_template(self) -> Any:
        """``fill(t, x, v)``."""
        raise NotImplementedError

    def read_state(self, data: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
        """(stamp ns, whose state (Odometry child frame / JointState frame), x, v)."""
        raise NotImplementedError

    def relay_topic(self, receiver_id: int) -> str:
        """The topic on which ``receiver_id`` gets this slave's position."""
        raise NotImplementedError

    def relay_template(self, frame_id: str) -> Any:
        """``fill(t, x)``."""
        raise NotImplementedError

    def read_relay(self, data: bytes) -> tuple[int, str, np.ndarray]:
        """(stamp ns, frame_id, position)."""
        raise NotImplementedError

    @property
    def command_topic(self) -> str:
        """This slave's command (this slave -> world)."""
        raise NotImplementedError

    def command_template(self) -> Any:
        """``fill(t, u)``."""
        raise NotImplementedError

    def read_command(self, data: bytes) -> tuple[int, str, np.ndarray]:
        """(stamp ns, frame_id, force or efforts)."""
        raise NotImplementedError

    def _sized(self, values: np.ndarray) -> np.ndarray:
        """Exactly ``dim`` values (a short array is padded with NaN, which the callers reject
        as non-finite)."""
        out = np.full(self.dim, np.nan)
        out[:min(self.dim, len(values))] = values[:self.dim]
        return out


@dataclass(frozen=True)
class TaskSpacePort(SlavePort):
    """A point in the world frame: Odometry, PoseStamped, WrenchStamped."""

    state_type: ClassVar[Any] = Odometry
    state_type_name: ClassVar[str] = 'nav_msgs/msg/Odometry'
    relay_type: ClassVar[Any] = PoseStamped
    relay_type_name: ClassVar[str] = 'geometry_msgs/msg/PoseStamped'
    command_type: ClassVar[Any] = WrenchStamped
    command_type_name: ClassVar[str] = 'geometry_msgs/msg/WrenchStamped'

    @property
    def state_topic(self) -> str:
        return topics.odom(self.slave_id)

    def state_template(self) -> Any:
        return wire.odometry_template(topics.WORLD_FRAME, self.frame)

    def read_state(self, data: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
        return wire.read_odometry(data)

    def relay_topic(self, receiver_id: int) -> str:
        return topics.relay(receiver_id, self.slave_id)

    def relay_template(self, frame_id: str) -> Any:
        return wire.pose_template(frame_id)

    def read_relay(self, data: bytes) -> tuple[int, str, np.ndarray]:
        return wire.read_pose_stamped(data)

    @property
    def command_topic(self) -> str:
        return topics.cmd_force(self.slave_id)

    def command_template(self) -> Any:
        return wire.wrench_template(self.frame)

    def read_command(self, data: bytes) -> tuple[int, str, np.ndarray]:
        return wire.read_wrench_stamped(data)


@dataclass(frozen=True)
class JointSpacePort(SlavePort):
    """Joint angles, rates and efforts: sensor_msgs/JointState with the model's names."""

    joint_names: tuple[str, ...] = ()
    state_type: ClassVar[Any] = JointState
    state_type_name: ClassVar[str] = 'sensor_msgs/msg/JointState'
    relay_type: ClassVar[Any] = JointState
    relay_type_name: ClassVar[str] = 'sensor_msgs/msg/JointState'
    command_type: ClassVar[Any] = JointState
    command_type_name: ClassVar[str] = 'sensor_msgs/msg/JointState'

    @classmethod
    def of(cls, model: Any, slave_id: int, dim: int) -> SlavePort:
        return cls(slave_id, dim, tuple(model.joint_names(slave_id)))

    @property
    def state_topic(self) -> str:
        return topics.joint_states(self.slave_id)

    def state_template(self) -> Any:
        return wire.JointStateTemplate(list(self.joint_names), self.frame,
                                       ('position', 'velocity'))

    def read_state(self, data: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
        t, frame, x, v, _ = wire.read_joint_state(data)
        return t, frame, self._sized(x), self._sized(v)

    def relay_topic(self, receiver_id: int) -> str:
        return topics.relay_joints(receiver_id, self.slave_id)

    def relay_template(self, frame_id: str) -> Any:
        return wire.JointStateTemplate(list(self.joint_names), frame_id, ('position',))

    def read_relay(self, data: bytes) -> tuple[int, str, np.ndarray]:
        t, frame, x, _, _ = wire.read_joint_state(data)
        return t, frame, self._sized(x)

    @property
    def command_topic(self) -> str:
        return topics.joint_command(self.slave_id)

    def command_template(self) -> Any:
        return wire.JointStateTemplate(list(self.joint_names), self.frame, ('effort',))

    def read_command(self, data: bytes) -> tuple[int, str, np.ndarray]:
        t, frame, _, _, effort = wire.read_joint_state(data)
        return t, frame, self._sized(effort)


PORTS: dict[str, type[SlavePort]] = {'task_space': TaskSpacePort,
                                     'joint_space': JointSpacePort}


def slave_port(scenario: Any, slave_id: int) -> SlavePort:
    """The port of slave ``slave_id`` (1-based) of a scenario, of the kind its model names."""
    model = scenario.slave_models[slave_id - 1]
    return PORTS[model.port].of(model, slave_id, scenario.dim)


def slave_ports(scenario: Any) -> list[SlavePort]:
    """Every slave's port, slave 1 first."""
    return [slave_port(scenario, i + 1) for i in range(scenario.n_slaves)]

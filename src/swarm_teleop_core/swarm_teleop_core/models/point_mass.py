"""Point-mass slaves: M = m I, C = 0 (the case of (1) with lambda_1 = lambda_2 = m and c = 0)."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

_AXES = ('1 0 0', '0 1 0', '0 0 1')
KEYS = {'mass': True}  # scenario keys (required?) besides position, velocity and model


@dataclass(frozen=True)
class PointMass:
    """M_i = m_i I, C_i = 0: lambda_i1 = lambda_i2 = m_i, c_i = 0."""

    mass: float
    dof: int = 0  # 0: any dimension (the scenario's dim)
    name: str = 'point_mass'
    constant_inertia: bool = True
    port = 'task_space'  # Odometry / PoseStamped / WrenchStamped (swarm_ros_common.ports)
    unit: str = 'm'  # positions in metres (REP 103)

    @property
    def inertia_bounds(self) -> tuple[float, float]:
        return (self.mass, self.mass)

    @property
    def coriolis_bound(self) -> float:
        return 0.0

    @property
    def radius_allowance(self) -> float:
        """How much shorter than r the law's radius is (0: the state is the body)."""
        return 0.0

    def law_position(self, position: np.ndarray) -> np.ndarray:
        """The law's state from the scenario's ``position`` (here the same)."""
        return np.asarray(position, dtype=float)

    @property
    def is_point_mass(self) -> bool:
        """True: M = m I, C = 0 (the paper's point masses; the exact ZOH paths apply)."""
        return True

    @property
    def rebuilt_from_mass(self) -> bool:
        """True for this class itself (not for a subclass, which adds parameters)."""
        return type(self) is PointMass

    @property
    def certificate_dynamics(self) -> tuple[str, Any]:
        """('point_mass', m): the certificate checks M = m I, C = 0 exactly."""
        return ('point_mass', self.mass)

    @property
    def base_reach(self) -> float:
        """0: its coordinates are world positions (no fixed base)."""
        return 0.0

    @property
    def stack_key(self) -> Any:
        """None: equal point masses are grouped and evaluated through the model."""
        return None

    def stack(self, models: Any) -> Any:
        """Point masses are never stacked (``stack_key`` is None)."""
        raise NotImplementedError('point masses are grouped, not stacked')

    @property
    def speed_limit(self) -> float:
        """inf: a point mass has no actuator limit of its own."""
        return math.inf

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(self.mass * np.eye(x.shape[-1]),
                               x.shape[:-1] + (x.shape[-1],) * 2).copy()

    def christoffel(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.zeros(x.shape[:-1] + (x.shape[-1],) * 3)

    def mass_matrix_rate(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.zeros(x.shape[:-1] + (x.shape[-1],) * 2)

    def joint_names(self, index: int) -> list[str]:
        return [f's{index}_{axis}' for axis in 'xyz']

    def mjcf_bodies(self, index: int, dim: int, base: np.ndarray, radius: float = 0.05) -> str:
        """One free body on ``dim`` slide joints: M xddot = F exactly (no friction, armature)."""
        names = self.joint_names(index)[:dim]
        joints = ''.join(
            f'<joint name="{names[a]}" type="slide" axis="{_AXES[a]}" damping="0" '
            f'armature="0" frictionloss="0" limited="false"/>' for a in range(dim))
        inertia = 0.4 * self.mass * radius * radius
        return (f'<body name="slave_{index}" pos="0 0 0">{joints}'
                f'<inertial pos="0 0 0" mass="{self.mass!r}" diaginertia="{inertia!r} '
                f'{inertia!r} {inertia!r}"/>'
                f'<geom type="sphere" size="{radius!r}" contype="0" conaffinity="0" mass="0"/>'
                f'</body>')

    def describe(self) -> dict[str, Any]:
        return {'model': self.name, 'mass': self.mass, 'lambda1': self.mass,
                'lambda2': self.mass, 'c': 0.0, 'bounds': 'exact (M = m I, C = 0)'}


def parse(entry: dict[str, Any], dim: int, check: Any) -> PointMass | None:
    """A point-mass slave from its scenario entry (None if a problem was recorded); ``check``
    validates numbers and records problems (``scenario.EntryCheck``)."""
    mass = check.positive('mass', entry['mass'])
    return None if mass is None else PointMass(mass)

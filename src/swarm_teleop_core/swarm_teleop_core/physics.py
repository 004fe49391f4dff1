"""Physics backends behind one small interface, so the law and the world run without ROS.

A backend integrates M_i(x_i) xddot_i + C_i xdot_i = F_i for every slave, with F_i held constant
over each call of :meth:`PhysicsBackend.step` (zero-order hold of the sampled controller).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class PhysicsBackend(Protocol):
    """What the world simulator and the offline simulator need from a physics engine."""

    n_slaves: int
    dim: int
    timestep: float

    @property
    def time(self) -> float:
        """Simulated time [s]."""

    @property
    def positions(self) -> np.ndarray:
        """(N, n) copy of the slaves' positions."""

    @property
    def velocities(self) -> np.ndarray:
        """(N, n) copy of the slaves' velocities."""

    def reset(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Place the slaves and set time to zero."""

    def step(self, forces: np.ndarray, duration: float) -> None:
        """Apply ``forces`` (N, n) constantly for ``duration`` (a whole number of timesteps)."""

    def inertia_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lambda_i1, lambda_i2) per slave, read from the engine's mass matrix (P.1)."""


def substeps(duration: float, timestep: float) -> int:
    """Number of physics steps in ``duration``; it must be a whole number."""
    count = duration / timestep
    rounded = int(round(count))
    if rounded < 1 or abs(count - rounded) > 1e-6 * max(1.0, count):
        raise ValueError(f'duration {duration:g} s is not a whole number of '
                         f'{timestep:g} s physics steps')
    return rounded


class PointMassBackend:
    """Point masses M_i = m_i I, C_i = 0, integrated exactly under a held force."""

    def __init__(self, masses: np.ndarray, dim: int, timestep: float) -> None:
        self.masses = np.asarray(masses, dtype=float)
        self.n_slaves = int(self.masses.shape[0])
        self.dim = int(dim)
        self.timestep = float(timestep)
        self._x = np.zeros((self.n_slaves, self.dim))
        self._v = np.zeros((self.n_slaves, self.dim))
        self._t = 0.0

    @property
    def time(self) -> float:
        return self._t

    @property
    def positions(self) -> np.ndarray:
        return self._x.copy()

    @property
    def velocities(self) -> np.ndarray:
        return self._v.copy()

    def reset(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        self._x = np.array(positions, dtype=float).reshape(self.n_slaves, self.dim)
        self._v = np.array(velocities, dtype=float).reshape(self.n_slaves, self.dim)
        self._t = 0.0

    def step(self, forces: np.ndarray, duration: float) -> None:
        substeps(duration, self.timestep)
        a = np.asarray(forces, dtype=float) / self.masses[:, None]
        self._x += self._v * duration + 0.5 * a * duration * duration
        self._v += a * duration
        self._t += duration

    def inertia_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.masses.copy(), self.masses.copy()

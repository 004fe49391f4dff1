"""MuJoCo backend: every slave as its model builds it (``models/``), no gravity, no contacts.

Point masses are free bodies on ``dim`` slide joints (Euler integrator, exact for M = m I);
planar arms are chains of hinge joints with explicit inertials and armature (RK4, which suits a
configuration-dependent M). Slave k's ``dim`` coordinates are qpos[k dim:(k + 1) dim].
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .models import PointMass
from .physics import substeps

ARM_SPACING = 2.2  # arm bases this many reaches apart: neighbouring arms never touch


def slaves_mjcf(masses: np.ndarray, dim: int, timestep: float, radius: float = 0.05) -> str:
    """MJCF of a point-mass swarm: M_i xddot_i = F_i exactly (no friction, damping, armature,
    contact)."""
    return models_mjcf([PointMass(float(m)) for m in masses], dim, timestep)


def models_mjcf(models: Sequence[Any], dim: int, timestep: float) -> str:
    """MJCF of the swarm, each slave's bodies from its model; arm bases on a row along x."""
    bodies, base_x = [], 0.0
    for k, model in enumerate(models):
        base = np.zeros(3)
        reach = model.base_reach  # 0: the model's coordinates are world positions
        if reach > 0.0:
            base[0] = base_x
            base_x += ARM_SPACING * reach
        bodies.append(model.mjcf_bodies(k + 1, dim, base))
    integrator = 'Euler' if all(m.constant_inertia for m in models) else 'RK4'
    return ('<mujoco model="swarm">'
            f'<option timestep="{timestep!r}" gravity="0 0 0" integrator="{integrator}">'
            '<flag contact="disable"/></option>'
            f'<worldbody>{"".join(bodies)}</worldbody></mujoco>')


class MujocoBackend:
    """The default world physics; joint-space forces are applied through ``qfrc_applied``."""

    def __init__(self, masses: np.ndarray, dim: int, timestep: float,
                 models: Sequence[Any] | None = None) -> None:
        import mujoco  # imported here so the core never needs MuJoCo unless this is used

        self._mj = mujoco
        self.masses = np.asarray(masses, dtype=float)
        self.n_slaves = int(self.masses.shape[0])
        self.dim = int(dim)
        self.timestep = float(timestep)
        self.models = list(models) if models else [PointMass(float(m)) for m in self.masses]
        self.model = mujoco.MjModel.from_xml_string(models_mjcf(self.models, dim, timestep))
        self.data = mujoco.MjData(self.model)

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def positions(self) -> np.ndarray:
        return self.data.qpos.reshape(self.n_slaves, self.dim).copy()

    @property
    def velocities(self) -> np.ndarray:
        return self.data.qvel.reshape(self.n_slaves, self.dim).copy()

    def reset(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[:] = np.asarray(positions, dtype=float).ravel()
        self.data.qvel[:] = np.asarray(velocities, dtype=float).ravel()
        self._mj.mj_forward(self.model, self.data)

    def step(self, forces: np.ndarray, duration: float) -> None:
        count = substeps(duration, self.timestep)
        self.data.qfrc_applied[:] = np.asarray(forces, dtype=float).ravel()
        for _ in range(count):
            self._mj.mj_step(self.model, self.data)

    def mass_matrices(self) -> np.ndarray:
        """Each slave's block of the engine's joint-space inertia (mj_fullM), (N, n, n)."""
        full = np.zeros((self.model.nv, self.model.nv))
        self._mj.mj_fullM(self.model, self.data, full)
        d = self.dim
        return np.stack([full[k * d:(k + 1) * d, k * d:(k + 1) * d]
                         for k in range(self.n_slaves)])

    def bias_forces(self) -> np.ndarray:
        """C(x, xdot) xdot per slave as the engine computes it (qfrc_bias; no gravity), (N, n)."""
        return self.data.qfrc_bias.reshape(self.n_slaves, self.dim).copy()

    def inertia_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Extreme eigenvalues of each slave's M at the CURRENT state (P.1 at this x)."""
        eig = np.linalg.eigvalsh(self.mass_matrices())
        return eig[:, 0].copy(), eig[:, -1].copy()

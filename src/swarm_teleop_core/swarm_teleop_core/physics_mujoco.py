"""MuJoCo backend: each slave a free body on ``dim`` slide joints, no gravity, no contacts."""

from __future__ import annotations

import numpy as np

from .physics import substeps

_AXES = ('1 0 0', '0 1 0', '0 0 1')


def slaves_mjcf(masses: np.ndarray, dim: int, timestep: float, radius: float = 0.05) -> str:
    """MJCF of the swarm: M_i xddot_i = F_i exactly (no friction, damping, armature, contact)."""
    bodies = []
    for k, mass in enumerate(float(m) for m in masses):
        joints = ''.join(
            f'<joint name="s{k + 1}_{"xyz"[a]}" type="slide" axis="{_AXES[a]}" damping="0" '
            f'armature="0" frictionloss="0" limited="false"/>' for a in range(dim))
        inertia = 0.4 * mass * radius * radius
        bodies.append(
            f'<body name="slave_{k + 1}" pos="0 0 0">{joints}'
            f'<inertial pos="0 0 0" mass="{mass!r}" diaginertia="{inertia!r} {inertia!r} '
            f'{inertia!r}"/>'
            f'<geom type="sphere" size="{radius!r}" contype="0" conaffinity="0" mass="0"/>'
            f'</body>')
    return ('<mujoco model="swarm">'
            f'<option timestep="{timestep!r}" gravity="0 0 0" integrator="Euler">'
            '<flag contact="disable"/></option>'
            f'<worldbody>{"".join(bodies)}</worldbody></mujoco>')


class MujocoBackend:
    """The default world physics; joint-space forces are applied through ``qfrc_applied``."""

    def __init__(self, masses: np.ndarray, dim: int, timestep: float) -> None:
        import mujoco  # imported here so the core never needs MuJoCo unless this is used

        self._mj = mujoco
        self.masses = np.asarray(masses, dtype=float)
        self.n_slaves = int(self.masses.shape[0])
        self.dim = int(dim)
        self.timestep = float(timestep)
        self.model = mujoco.MjModel.from_xml_string(slaves_mjcf(self.masses, dim, timestep))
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

    def inertia_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        full = np.zeros((self.model.nv, self.model.nv))
        self._mj.mj_fullM(self.model, self.data, full)
        lam1, lam2 = np.zeros(self.n_slaves), np.zeros(self.n_slaves)
        for k in range(self.n_slaves):
            block = full[k * self.dim:(k + 1) * self.dim, k * self.dim:(k + 1) * self.dim]
            eig = np.linalg.eigvalsh(block)
            lam1[k], lam2[k] = eig[0], eig[-1]
        return lam1, lam2

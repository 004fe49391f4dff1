"""The Euler-Lagrange plant (1) of any slave model: integration under a held force, and the
linearisation of one sampled period (for the sampled-loop and delay analysis).

M_i(x_i) xddot_i + C_i(x_i, xdot_i) xdot_i = F_i, F_i held over each control period (zero-order
hold). ``ELBackend`` integrates it with classic RK4 at the physics timestep (the integrator the
MuJoCo world uses for arms), so the offline simulator and the world step the same plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .models import forward_acceleration
from .physics import PointMassBackend, substeps


def _groups(models: Sequence[Any]) -> list[tuple[Any, np.ndarray]]:
    """(acceleration, slave indices) for each group of slaves evaluated at once: models with
    one ``stack_key`` stacked by the model's ``stack`` (planar arms of one number of joints:
    ``planar_arm.ArmStack``), other equal models together."""
    found: dict[tuple[bool, Any], list[int]] = {}
    for i, m in enumerate(models):
        stack_key = m.stack_key
        key = (True, stack_key) if stack_key is not None else (False, m)
        found.setdefault(key, []).append(i)
    out: list[tuple[Any, np.ndarray]] = []
    for (stacked, key), idx in found.items():
        if stacked:
            stack = models[idx[0]].stack([models[i] for i in idx])
            out.append((stack.acceleration, np.array(idx)))
        else:
            out.append((lambda x, v, F, m=key: forward_acceleration(m, x, v, F),
                        np.array(idx)))
    return out


def swarm_acceleration(groups: list[tuple[Any, np.ndarray]], x: np.ndarray, v: np.ndarray,
                       forces: np.ndarray) -> np.ndarray:
    """xddot_i = M_i^-1 (F_i - C_i xdot_i) for every slave, shape (N, n)."""
    if len(groups) == 1:
        return groups[0][0](x, v, forces)
    out = np.empty_like(x)
    for acceleration, idx in groups:
        out[idx] = acceleration(x[idx], v[idx], forces[idx])
    return out


class ELBackend:
    """Any slave models, integrated by RK4 at ``timestep`` under the held force."""

    def __init__(self, models: Sequence[Any], dim: int, timestep: float) -> None:
        self.models = list(models)
        self.n_slaves = len(self.models)
        self.dim = int(dim)
        self.timestep = float(timestep)
        self._groups = _groups(self.models)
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
        count = substeps(duration, self.timestep)
        F = np.asarray(forces, dtype=float)
        dt = self.timestep
        x, v = self._x, self._v
        acc = self._acceleration
        for _ in range(count):
            a1 = acc(x, v, F)
            x2, v2 = x + 0.5 * dt * v, v + 0.5 * dt * a1
            a2 = acc(x2, v2, F)
            x3, v3 = x + 0.5 * dt * v2, v + 0.5 * dt * a2
            a3 = acc(x3, v3, F)
            x4, v4 = x + dt * v3, v + dt * a3
            a4 = acc(x4, v4, F)
            x = x + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self._x, self._v = x, v
        self._t += duration

    def _acceleration(self, x: np.ndarray, v: np.ndarray, F: np.ndarray) -> np.ndarray:
        return swarm_acceleration(self._groups, x, v, F)

    def mass_matrices(self) -> np.ndarray:
        """M_i(x_i) at the current state, (N, n, n)."""
        return np.stack([m.mass_matrix(self._x[i]) for i, m in enumerate(self.models)])

    def inertia_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Extreme eigenvalues of each M_i at the CURRENT state."""
        eig = np.linalg.eigvalsh(self.mass_matrices())
        return eig[:, 0].copy(), eig[:, -1].copy()


def default_backend(scenario: Any, period: float) -> Any:
    """The offline simulator's plant: point masses exactly (step = the period, as before),
    any other model by RK4 at the scenario's physics timestep."""
    if scenario.point_masses_only:
        return PointMassBackend(scenario.masses, scenario.dim, period)
    return ELBackend(scenario.slave_models, scenario.dim, scenario.timestep)


UNSTABLE_GROWTH = 1e6  # the transition of a period whose held force overflows the plant


@dataclass(frozen=True)
class SampledPlant:
    """One sampled period of the plant linearised at (x0, v0, F0):
    [x+; v+] = A [x; v] + B F (deviations), A (2Nn, 2Nn), B (2Nn, Nn); state order
    [x_1 .. x_N, v_1 .. v_N] as in ``analysis``."""

    A: np.ndarray
    B: np.ndarray


class _Stacked:
    """An ``ArmStack`` where ``forward_acceleration`` expects a model (``_held_period``)."""

    def __init__(self, stack: Any) -> None:
        self.acceleration = stack.acceleration


_STACKS: dict[tuple, Any] = {}


def _stack_for(models: tuple, copies: int) -> Any:
    """The models, each ``copies`` times in a row, as one stack of the models' own ``stack``
    (cached); None unless every model has one ``stack_key`` that is not None (planar arms of
    one number of joints)."""
    if not models or len({m.stack_key for m in models}) != 1 or models[0].stack_key is None:
        return None
    key = (models, copies)
    if key not in _STACKS:
        if len(_STACKS) > 32:
            _STACKS.clear()
        _STACKS[key] = _Stacked(models[0].stack([m for m in models for _ in range(copies)]))
    return _STACKS[key]


def _held_period(model: Any, x: np.ndarray, v: np.ndarray, F: np.ndarray, period: float,
                 steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, v) after ``period`` under the held force F, RK4 in ``steps`` steps, batched over the
    leading axis (perturbed copies of one slave, or of every slave: ``_stack_for``)."""
    dt = period / steps
    for _ in range(steps):
        a1 = forward_acceleration(model, x, v, F)
        a2 = forward_acceleration(model, x + 0.5 * dt * v, v + 0.5 * dt * a1, F)
        v2 = v + 0.5 * dt * a1
        v3 = v + 0.5 * dt * a2
        a3 = forward_acceleration(model, x + 0.5 * dt * v2, v3, F)
        v4 = v + dt * a3
        a4 = forward_acceleration(model, x + dt * v3, v4, F)
        x = x + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return x, v


def sampled_plant(models: Sequence[Any], x: np.ndarray, v: np.ndarray, forces: np.ndarray,
                  period: float, steps: int = 8, delta: float = 1e-6) -> SampledPlant:
    """The derivative of one held period of the plant (1) at (x, v, F): the map
    (x_k, v_k, F) -> (x_k+1, v_k+1) integrated by RK4 in ``steps`` steps (the world's physics
    steps), differentiated by central differences (all perturbations of a slave integrated
    at once). It includes d(M^-1 F)/dx, which is not zero when M depends on x."""
    n, d = x.shape
    size = n * d
    A = np.zeros((2 * size, 2 * size))
    B = np.zeros((2 * size, size))
    eye = np.eye(3 * d) * delta
    bases = np.concatenate([x, v, np.asarray(forces, dtype=float)], axis=1)  # (n, 3d)
    # every slave's 6d perturbed copies, integrated together: (n, 6d, 3d)
    batch = np.concatenate([bases[:, None, :] + eye, bases[:, None, :] - eye], axis=1)
    with np.errstate(all='ignore'):  # an overflowing period is caught below
        stacked = _stack_for(tuple(models), 6 * d)
        if stacked is not None:
            flat = batch.reshape(-1, 3 * d)
            xs, vs = _held_period(stacked, flat[:, :d], flat[:, d:2 * d], flat[:, 2 * d:],
                                  period, steps)
            outs = np.concatenate([xs, vs], axis=1).reshape(n, 6 * d, 2 * d)
        else:
            outs = np.empty((n, 6 * d, 2 * d))
            for i, model in enumerate(models):
                xs, vs = _held_period(model, batch[i, :, :d], batch[i, :, d:2 * d],
                                      batch[i, :, 2 * d:], period, steps)
                outs[i] = np.concatenate([xs, vs], axis=1)
    for i in range(n):
        jac = (outs[i, :3 * d] - outs[i, 3 * d:]).T / (2.0 * delta)  # (2d, 3d)
        rows = np.r_[i * d:(i + 1) * d, size + i * d:size + (i + 1) * d]
        A[np.ix_(rows, rows)] = jac[:, :2 * d]
        B[rows, i * d:(i + 1) * d] = jac[:, 2 * d:]
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        # the held force overflows the plant within one period: as unstable as it gets
        return SampledPlant(UNSTABLE_GROWTH * np.eye(2 * size), np.zeros((2 * size, size)))
    return SampledPlant(A, B)


def plant_for(scenario: Any, design: Any, period: float) -> Any:
    """What ``analysis.law_spectral_radius`` needs as its plant: the masses for point masses
    (today's exact ZOH, unchanged), else the EL plant's sampled period linearised at
    (x(0), xdot(0)) under the design's own force u(x(0), xdot(0))."""
    if scenario.point_masses_only:
        return scenario.masses
    from .law import swarm_law
    u, _ = swarm_law(scenario.positions, scenario.velocities, scenario.tree, design.gains())
    steps = max(1, int(round(period / scenario.timestep)))
    return sampled_plant(scenario.slave_models, scenario.positions, scenario.velocities, u,
                         period, steps)


def _mujoco(scenario: Any) -> Any:
    from .physics_mujoco import MujocoBackend  # MuJoCo only when asked for
    return MujocoBackend(scenario.masses, scenario.dim, scenario.timestep,
                         scenario.models or None)


def _analytic(scenario: Any) -> Any:
    if scenario.point_masses_only:
        return PointMassBackend(scenario.masses, scenario.dim, scenario.timestep)
    return ELBackend(scenario.slave_models, scenario.dim, scenario.timestep)


# the world's physics backends by name (world_sim parameter ``physics``)
PHYSICS = {'mujoco': _mujoco, 'point_mass': _analytic}


def world_backend(physics: str, scenario: Any) -> Any:
    """The world's physics by name (``PHYSICS``): ``mujoco`` (every model's own bodies) or
    ``point_mass`` (exact for point masses; the RK4 EL plant for any other model)."""
    if physics not in PHYSICS:
        raise ValueError(f'unknown physics {physics!r} (choose from {", ".join(PHYSICS)})')
    return PHYSICS[physics](scenario)


def inertia_excursions(backend: Any, models: Sequence[Any], rtol: float = 1e-9
                       ) -> list[tuple[int, float, float]]:
    """Slaves whose M(x) at the backend's current state leaves [lambda_1, lambda_2] (P.1) of
    their model: (slave index, smallest, largest eigenvalue)."""
    lam1, lam2 = backend.inertia_bounds()
    out = []
    for i, model in enumerate(models):
        lo, hi = model.inertia_bounds
        if lam1[i] < lo * (1.0 - rtol) or lam2[i] > hi * (1.0 + rtol):
            out.append((i, float(lam1[i]), float(lam2[i])))
    return out

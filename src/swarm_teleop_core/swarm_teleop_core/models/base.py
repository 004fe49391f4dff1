"""What every slave model provides: the Euler-Lagrange dynamics (1) and its properties P.1-P.3.

A model is M(x), C(x, xdot) (vectorised over leading axes), the bounds lambda_1, lambda_2 (P.1)
and c (P.3) certified over the WHOLE configuration space (never read at the current state), the
MuJoCo bodies that realise it and the joint names its node publishes.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class SlaveModel(Protocol):
    """An n-DOF Euler-Lagrange slave M(x) xddot + C(x, xdot) xdot = u (1)."""

    name: str
    dof: int
    constant_inertia: bool
    port: str  # the kind of its topics (swarm_ros_common.ports.PORTS): task_space, joint_space

    @property
    def radius_allowance(self) -> float:
        """How much shorter than r the law's radius must be so that the bodies stay within r
        (unicycle: 2d; 0 when the state is the body itself)."""

    def law_position(self, position: np.ndarray) -> np.ndarray:
        """The law's state x_i(0) from the scenario entry's ``position``."""
    unit: str  # of a coordinate x_i (and of r, link lengths, margins): 'm', or 'rad'

    @property
    def inertia_bounds(self) -> tuple[float, float]:
        """(lambda_1, lambda_2): lambda_1 I <= M(x) <= lambda_2 I for every x (P.1)."""

    @property
    def coriolis_bound(self) -> float:
        """c with |C(x, y) z| <= c |y| |z| for every x, y, z (P.3)."""

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        """M(x), shape (..., n, n)."""

    def christoffel(self, x: np.ndarray) -> np.ndarray:
        """Gamma(x), shape (..., n, n, n), with C(x, y)_kj = sum_m Gamma_kjm y_m (P.3: linear
        in y) and Gamma_kjm = (dM_kj/dx_m + dM_km/dx_j - dM_jm/dx_k) / 2 (so P.2 holds)."""

    def mass_matrix_rate(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """dM/dt along xdot, shape (..., n, n)."""

    def mjcf_bodies(self, index: int, dim: int, base: np.ndarray) -> str:
        """MJCF of this slave (joints named ``joint_names(index)`` in order) at ``base``."""

    def joint_names(self, index: int) -> list[str]:
        """Names of the n coordinates of slave ``index`` (1-based), as its node publishes."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (model name, parameters, bounds and how they were certified)."""

    # What the code outside models/ asks a model instead of testing its class:

    @property
    def is_point_mass(self) -> bool:
        """True when M(x) = m I and C = 0 for every x (the paper's point masses, ``mass`` = m):
        the exact zero-order-hold plant, the closed-form certificate and ``Scenario.masses``
        apply; False sends the slave through the general Euler-Lagrange paths."""

    @property
    def rebuilt_from_mass(self) -> bool:
        """True when ``PointMass(mass)`` is this model: a scenario of such slaves keeps only
        their masses (``Scenario.models`` empty)."""

    @property
    def certificate_dynamics(self) -> tuple[str, Any]:
        """(kind, parameters) the certificate rebuilds M and C from on its own (``safe_set``,
        ``proof``; never this class's M): ('point_mass', m) or ('rigid_planar_chain', links).
        A kind the certificate does not know leaves P.1 and P.3 sampled, not proven."""

    @property
    def base_reach(self) -> float:
        """How far its bodies reach from a fixed base [m] (MuJoCo puts such bases on a row,
        ``physics_mujoco.ARM_SPACING`` reaches apart); 0 when its coordinates are positions
        in the world (no fixed base)."""

    @property
    def stack_key(self) -> Any:
        """Slaves whose models share one key that is not None are integrated together by
        ``stack`` (one batched evaluation); None: equal models are grouped, each group
        through ``forward_acceleration``."""

    def stack(self, models: Any) -> Any:
        """An object whose ``acceleration(x, v, F)`` evaluates (1) for all ``models`` (which
        share this model's ``stack_key``) at once, shapes (len(models), n)."""

    @property
    def speed_limit(self) -> float:
        """The largest speed of the law's point its actuators allow [unit/s] (a unicycle's
        look-ahead point: min(v_max, d w_max)); inf without limits."""


def coriolis_matrix(model: SlaveModel, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    """C(x, xdot) of (1), shape (..., n, n), from the model's Christoffel symbols."""
    return np.einsum('...kjm,...m->...kj', model.christoffel(x), np.asarray(xdot, dtype=float))


def coriolis_force(model: SlaveModel, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    """C(x, xdot) xdot, shape (..., n)."""
    return np.einsum('...kj,...j->...k', coriolis_matrix(model, x, xdot),
                     np.asarray(xdot, dtype=float))


def forward_acceleration(model: SlaveModel, x: np.ndarray, xdot: np.ndarray,
                         force: np.ndarray) -> np.ndarray:
    """xddot = M(x)^-1 (F - C(x, xdot) xdot), the plant (1) solved for the acceleration
    (the model's own closed form when it has one, ``acceleration``)."""
    fast = getattr(model, 'acceleration', None)
    if fast is not None:
        return fast(x, xdot, force)
    rhs = np.asarray(force, dtype=float) - coriolis_force(model, x, xdot)
    return np.linalg.solve(model.mass_matrix(x), rhs[..., None])[..., 0]

"""Sampled-data stability: zero-order-hold discretisation of the linearised closed loop."""

from __future__ import annotations

import numpy as np

from .controllers import SwarmController


def jacobians(controller: SwarmController, x: np.ndarray, v: np.ndarray, step: float = 1e-6
              ) -> tuple[np.ndarray, np.ndarray]:
    """(du/dx, du/dv) of a whole-swarm controller by central differences, each (Nn, Nn)."""
    size = x.size
    jx, jv = np.zeros((size, size)), np.zeros((size, size))
    for col in range(size):
        for target, jac in ((x, jx), (v, jv)):
            plus, minus = target.copy(), target.copy()
            plus.flat[col] += step
            minus.flat[col] -= step
            args_p = (plus, v) if target is x else (x, plus)
            args_m = (minus, v) if target is x else (x, minus)
            jac[:, col] = (controller(*args_p)[0] - controller(*args_m)[0]).ravel() / (2 * step)
    return jx, jv


def zoh_closed_loop(jx: np.ndarray, jv: np.ndarray, masses: np.ndarray, dim: int,
                    period: float) -> np.ndarray:
    """Transition matrix of [x; v] over one period for point masses under held u = Jx x + Jv v.

    Exact ZOH of xddot = M^-1 u: x+ = x + h v + h^2/2 M^-1 u, v+ = v + h M^-1 u.
    """
    minv = np.repeat(1.0 / np.asarray(masses, dtype=float), dim)[:, None]
    h = period
    eye = np.eye(jx.shape[0])
    top = np.hstack([eye + 0.5 * h * h * minv * jx, h * eye + 0.5 * h * h * minv * jv])
    bottom = np.hstack([h * minv * jx, eye + h * minv * jv])
    return np.vstack([top, bottom])


def spectral_radius(transition: np.ndarray, dim: int) -> float:
    """Largest |eigenvalue| once the ``dim`` rigid-translation modes (eigenvalue 1) are removed.

    The law depends on positions only through differences, so translating the whole swarm is an
    exact eigenvector with eigenvalue 1; it is neither stable nor unstable and is excluded.
    """
    eig = np.linalg.eigvals(transition)
    order = np.argsort(np.abs(eig - 1.0))
    return float(np.max(np.abs(eig[order[dim:]]))) if eig.size > dim else 0.0


def sampled_spectral_radius(controller: SwarmController, x: np.ndarray, v: np.ndarray,
                            masses: np.ndarray, period: float) -> float:
    """Spectral radius of the ZOH-discretised loop linearised at (x, v)."""
    jx, jv = jacobians(controller, x, v)
    return spectral_radius(zoh_closed_loop(jx, jv, masses, x.shape[1], period), x.shape[1])

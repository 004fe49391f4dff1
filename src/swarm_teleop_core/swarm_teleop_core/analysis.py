"""Sampled-data stability: zero-order-hold discretisation of the linearised closed loop."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from .controllers import SwarmController
from .graph import Tree
from .law import swarm_coupling_gain, swarm_theta, SwarmGains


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
    with threadpool_limits(limits=1):  # threaded BLAS is many times slower at these sizes
        eig = np.linalg.eigvals(transition)
    order = np.argsort(np.abs(eig - 1.0))
    return float(np.max(np.abs(eig[order[dim:]]))) if eig.size > dim else 0.0


def sampled_spectral_radius(controller: SwarmController, x: np.ndarray, v: np.ndarray,
                            masses: np.ndarray, period: float) -> float:
    """Spectral radius of the ZOH-discretised loop linearised at (x, v)."""
    jx, jv = jacobians(controller, x, v)
    return spectral_radius(zoh_closed_loop(jx, jv, masses, x.shape[1], period), x.shape[1])


def law_jacobians(positions: np.ndarray, velocities: np.ndarray, tree: Tree,
                  gains: SwarmGains) -> tuple[np.ndarray, np.ndarray]:
    """Analytic (du/dx, du/dv) of the law (13) with K_i(t) of (22)/(24), each (Nn, Nn).

    u_i = -(sigma K_i + B_i) theta_i - (K_i + D_i) xdot_i (Remark 1), with
    d(a_ij x_ij)/dx_i = a_ij I + 8 P (r^2+Q) / den^3 x_ij x_ij^T (from (8) and (16)) and
    dK_i/dx_i = 2 sigma sum_j dLambda_ij/d(||x_ij||^2) x_ij (from (19) and (22)).
    """
    g = gains
    n_nodes, dim = positions.shape
    e = tree.edge_array
    x_e = positions[e[:, 0]] - positions[e[:, 1]]
    d2 = np.einsum('ij,ij->i', x_e, x_e)
    den = g.r * g.r - d2 + g.Q
    rq = g.r * g.r + g.Q
    a = 2.0 * g.P * rq / den ** 2
    b = 8.0 * g.P * rq / den ** 3
    theta = swarm_theta(positions, tree, g.P, g.Q, g.r)
    K = swarm_coupling_gain(positions, tree, g)
    dtheta = np.zeros((n_nodes * dim, n_nodes * dim))
    dK = np.zeros((n_nodes, n_nodes * dim))
    scale = (g.P * rq) ** 2
    eye = np.eye(dim)
    for k, (i, j) in enumerate(e):
        block = a[k] * eye + b[k] * np.outer(x_e[k], x_e[k])
        si, sj = slice(i * dim, (i + 1) * dim), slice(j * dim, (j + 1) * dim)
        dtheta[si, si] += block
        dtheta[si, sj] -= block
        dtheta[sj, sj] += block
        dtheta[sj, si] -= block
        for me, other, sign in ((i, j, 1.0), (j, i, -1.0)):
            lam2, c = g.lambda2[me], g.c[me]
            c1 = 16.0 * lam2 ** 2 * scale / g.eta[me]
            c2 = lam2 ** 2 * scale / g.gamma[me]
            c3 = c ** 2 * scale / (2.0 * g.zeta[me])
            dl = (c1 * (2 * d2[k] / den[k] ** 6 + 6 * d2[k] ** 2 / den[k] ** 7)
                  + c2 * 4 / den[k] ** 5 + c3 * (1 / den[k] ** 4 + 4 * d2[k] / den[k] ** 5))
            grad = 2.0 * g.sigma * dl * sign * x_e[k]  # d K_me / d x_me
            dK[me, me * dim:(me + 1) * dim] += grad
            dK[me, other * dim:(other + 1) * dim] -= grad
    coupling = np.repeat(g.sigma * K + g.B, dim)[:, None]
    jx = -coupling * dtheta
    jx -= np.repeat(g.sigma * theta + velocities, 1, axis=0).reshape(-1, 1) * \
        np.repeat(dK, dim, axis=0)
    jv = -np.diag(np.repeat(K + g.D, dim))
    return jx, jv


def law_spectral_radius(positions: np.ndarray, velocities: np.ndarray, tree: Tree,
                        gains: SwarmGains, masses: np.ndarray, period: float) -> float:
    """Spectral radius of the ZOH-discretised law (13) linearised at (x, v), analytically."""
    jx, jv = law_jacobians(positions, velocities, tree, gains)
    dim = positions.shape[1]
    return spectral_radius(zoh_closed_loop(jx, jv, masses, dim, period), dim)

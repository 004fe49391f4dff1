"""Sampled-data stability: zero-order-hold discretisation of the linearised closed loop."""

from __future__ import annotations

import numpy as np
from threadpoolctl import ThreadpoolController

from .controllers import SwarmController
from .el_plant import SampledPlant
from .graph import Tree
from .law import swarm_coupling_gain, swarm_theta, SwarmGains, theta_jacobian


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


def zoh_closed_loop(jx: np.ndarray, jv: np.ndarray, masses: np.ndarray | SampledPlant,
                    dim: int, period: float) -> np.ndarray:
    """Transition matrix of [x; v] over one period for point masses under held u = Jx x + Jv v.

    Exact ZOH of xddot = M^-1 u: x+ = x + h v + h^2/2 M^-1 u, v+ = v + h M^-1 u.
    ``masses`` may instead be an ``el_plant.SampledPlant`` (any slave model): then
    [x+; v+] = A [x; v] + B u with its A, B.
    """
    if isinstance(masses, SampledPlant):
        gain = np.hstack([jx, jv])
        return masses.A + masses.B @ gain
    minv = np.repeat(1.0 / np.asarray(masses, dtype=float), dim)[:, None]
    h = period
    eye = np.eye(jx.shape[0])
    top = np.hstack([eye + 0.5 * h * h * minv * jx, h * eye + 0.5 * h * h * minv * jv])
    bottom = np.hstack([h * minv * jx, eye + h * minv * jv])
    return np.vstack([top, bottom])


_THREADPOOLS: list[ThreadpoolController] = []


def _single_threaded():
    """BLAS limited to one thread; the controller is built once (building one scans every
    loaded library and costs more than the eigenvalues)."""
    if not _THREADPOOLS:
        _THREADPOOLS.append(ThreadpoolController())
    return _THREADPOOLS[0].limit(limits=1)


def spectral_radius(transition: np.ndarray, dim: int) -> float:
    """Largest |eigenvalue| once the ``dim`` rigid-translation modes (eigenvalue 1) are removed.

    The law depends on positions only through differences, so translating the whole swarm is an
    exact eigenvector with eigenvalue 1; it is neither stable nor unstable and is excluded.
    """
    with _single_threaded():  # threaded BLAS is many times slower at these sizes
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

    u_i = -(sigma K_i + B_i) theta_i - (K_i + D_i) xdot_i (Remark 1), with d theta / dx from
    ``theta_jacobian`` ((8), (16)) and dK_i/dx_i = sigma sum_j dLambda_ij/dx_i ((19), (22)).
    Block (i, i) of du/dx is what slave i's own position moves, block (i, j) its neighbour's.
    """
    g = gains
    n_nodes, dim = positions.shape
    e = tree.edge_array
    x_e = positions[e[:, 0]] - positions[e[:, 1]]
    d2 = np.einsum('ij,ij->i', x_e, x_e)
    den = g.r * g.r - d2 + g.Q
    theta = swarm_theta(positions, tree, g.P, g.Q, g.r)
    K = swarm_coupling_gain(positions, tree, g)
    dtheta = theta_jacobian(positions, tree, g.P, g.Q, g.r)
    dK = np.zeros((n_nodes, n_nodes, dim))
    scale = (g.P * (g.r * g.r + g.Q)) ** 2
    for end, other, sign in ((e[:, 0], e[:, 1], 1.0), (e[:, 1], e[:, 0], -1.0)):
        lam2, c = g.lambda2[end], g.c[end]
        c1 = 16.0 * lam2 ** 2 * scale / g.eta[end]
        c2 = lam2 ** 2 * scale / g.gamma[end]
        c3 = c ** 2 * scale / (2.0 * g.zeta[end])
        # d Lambda / d(||x_ij||^2) of (19), times d(||x_ij||^2)/dx_i = 2 x_ij
        dl = (c1 * (2 * d2 / den ** 6 + 6 * d2 ** 2 / den ** 7)
              + c2 * 4 / den ** 5 + c3 * (1 / den ** 4 + 4 * d2 / den ** 5))
        grad = (2.0 * g.sigma * dl * sign)[:, None] * x_e
        np.add.at(dK, (end, end), grad)
        np.add.at(dK, (end, other), -grad)
    dK_flat = dK.reshape(n_nodes, n_nodes * dim)
    coupling = np.repeat(g.sigma * K + g.B, dim)[:, None]
    jx = -coupling * dtheta
    jx -= (g.sigma * theta + velocities).reshape(-1, 1) * np.repeat(dK_flat, dim, axis=0)
    jv = -np.diag(np.repeat(K + g.D, dim))
    return jx, jv


def split_own_neighbour(jx: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(own, neighbour) parts of du/dx: the diagonal dim x dim blocks and the rest."""
    n_nodes = jx.shape[0] // dim
    mask = np.kron(np.eye(n_nodes), np.ones((dim, dim))).astype(bool)
    return np.where(mask, jx, 0.0), np.where(mask, 0.0, jx)


def delayed_closed_loop(jx: np.ndarray, jv: np.ndarray, masses: np.ndarray | SampledPlant,
                        dim: int, period: float, relay_delay: int = 0,
                        compute_delay: float = 0) -> np.ndarray:
    """Transition matrix of the linearised sampled loop with late data.

    Slave i's force held over [t_k, t_k+1) is computed from its own state of step k - c
    (c = ``compute_delay``: 1 in realtime, where the force for state k is applied from step
    k + 1) and its neighbours' positions of step k - c - D (D = ``relay_delay``):
    u_k = J_own x_{k-c} + J_nb x_{k-c-D} + J_v v_{k-c}. The state is the history
    [x_k .. x_{k-c-D}, v_k .. v_{k-c}], so the matrix is (L + 1 + c + 1) Nn square with
    L = c + D; with no delay it equals ``zoh_closed_loop``.

    A fractional ``compute_delay`` c + a (an input delay, ``simulate``): point masses hold
    u_{k-1} for the first a h of the step and u_k for the rest, so
    x_{k+1} = x_k + h v_k + h^2 M^-1 (a (1 - a/2) u_{k-1} + (1 - a)^2 / 2 u_k) and
    v_{k+1} = v_k + h M^-1 (a u_{k-1} + (1 - a) u_k) (the state keeps one more step); other
    models' sampled plants cannot split a period, and are given c + 1 whole periods.
    """
    c = int(np.floor(compute_delay + 1e-9))
    a = float(compute_delay) - c
    if a < 1e-9:
        a = 0.0
    elif isinstance(masses, SampledPlant):
        c, a = c + 1, 0.0
    split = a > 0.0
    lag = c + int(relay_delay)
    if c == 0 and lag == 0 and not split:
        return zoh_closed_loop(jx, jv, masses, dim, period)
    size = jx.shape[0]
    j_own, j_nb = split_own_neighbour(jx, dim)
    h = period
    nx, nv = lag + 1 + split, c + 1 + split
    total = (nx + nv) * size
    T = np.zeros((total, total))

    def xs(k: int) -> slice:
        return slice(k * size, (k + 1) * size)

    def vs(k: int) -> slice:
        return slice((nx + k) * size, (nx + k + 1) * size)

    # u_k as a row-block over the state: own state at lag c, neighbours at lag c + D
    u_rows = np.zeros((size, total))
    u_rows[:, xs(c)] += j_own
    u_rows[:, xs(lag)] += j_nb
    u_rows[:, vs(c)] += jv
    old_rows = np.zeros((size, total))  # u_{k-1}: the same rows one step back
    if split:
        old_rows[:, xs(c + 1)] += j_own
        old_rows[:, xs(lag + 1)] += j_nb
        old_rows[:, vs(c + 1)] += jv
    eye = np.eye(size)
    if isinstance(masses, SampledPlant):  # any slave model
        T[xs(0)] = masses.B[:size] @ u_rows
        T[vs(0)] = masses.B[size:] @ u_rows
        for rows, part in ((xs(0), slice(0, size)), (vs(0), slice(size, 2 * size))):
            T[rows, xs(0)] += masses.A[part, :size]
            T[rows, vs(0)] += masses.A[part, size:]
    else:
        minv = np.repeat(1.0 / np.asarray(masses, dtype=float), dim)[:, None]
        T[xs(0)] = h * h * minv * (0.5 * (1 - a) ** 2 * u_rows + a * (1 - 0.5 * a) * old_rows)
        T[xs(0), xs(0)] += eye
        T[xs(0), vs(0)] += h * eye
        T[vs(0)] = h * minv * ((1 - a) * u_rows + a * old_rows)
        T[vs(0), vs(0)] += eye
    for k in range(1, nx):
        T[xs(k), xs(k - 1)] = eye
    for k in range(1, nv):
        T[vs(k), vs(k - 1)] = eye
    return T


def law_spectral_radius(positions: np.ndarray, velocities: np.ndarray, tree: Tree,
                        gains: SwarmGains, masses: np.ndarray, period: float,
                        relay_delay: int = 0, compute_delay: float = 0) -> float:
    """Spectral radius of the sampled law (13) linearised at (x, v), analytically, with
    neighbour positions ``relay_delay`` periods old and the force ``compute_delay`` periods
    late (fractional: ``delayed_closed_loop``)."""
    jx, jv = law_jacobians(positions, velocities, tree, gains)
    dim = positions.shape[1]
    return spectral_radius(delayed_closed_loop(jx, jv, masses, dim, period, relay_delay,
                                               compute_delay), dim)

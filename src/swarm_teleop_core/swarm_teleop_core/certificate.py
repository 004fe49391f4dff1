"""The Lyapunov certificate behind Theorem 1, evaluated exactly for Euler-Lagrange slaves.

Theorem 1 rests on (25): along the closed loop (1) + (13),
dV/dt <= -rho V + |f|^2 / (4 Gamma) with V of (14), whatever the operator force f. This module
computes dV/dt exactly for the slaves' models (M_i(x_i), C_i(x_i, xdot_i) of ``models/``; point
masses are M_i = m_i I, C_i = 0) and, at a configuration x, its worst case over every velocity
and every force. With P.2 used analytically (s^T Mdot s / 2 = s^T C s) and
M_i sdot_i + C_i s_i = u_i + sigma Delta_i (+ f) of (9), the margin at fixed x is a quadratic
in the sliding variables s (C_i(x_i, xdot_i) is linear in xdot_i = s_i - sigma theta_i), so its
supremum is found in closed form.

The ``masses`` argument of every function is either the point masses (an array, as before) or
the sequence of slave models. It is a check of a design, used by the tests, ``proof.py`` and
the ``design`` report; the controller never needs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from .design import Design
from .graph import Tree
from .law import potential_energy, sliding_surface, swarm_law, swarm_mismatch_sum, swarm_theta, \
    theta_jacobian
from .models import all_point_masses, coriolis_matrix, forward_acceleration, PointMass

Models: TypeAlias = 'np.ndarray | Sequence[Any]'  # point masses, or slave models


def as_models(masses: Any) -> list[Any]:
    """The slave models: an array of point masses becomes ``PointMass`` models."""
    if isinstance(masses, np.ndarray) or (len(masses) and
                                          isinstance(masses[0], (int, float, np.floating))):
        return [PointMass(float(m)) for m in np.asarray(masses, dtype=float)]
    return list(masses)


def mass_matrices(x: np.ndarray, models: Sequence[Any]) -> np.ndarray:
    """M_i(x_i) for every slave, shape (N, n, n)."""
    return np.stack([m.mass_matrix(x[i]) for i, m in enumerate(models)])


def coriolis_matrices(x: np.ndarray, v: np.ndarray, models: Sequence[Any]) -> np.ndarray:
    """C_i(x_i, v_i) for every slave, shape (N, n, n)."""
    return np.stack([coriolis_matrix(m, x[i], v[i]) for i, m in enumerate(models)])


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    n, d, _ = blocks.shape
    out = np.zeros((n * d, n * d))
    for i in range(n):
        out[i * d:(i + 1) * d, i * d:(i + 1) * d] = blocks[i]
    return out


def b_values(design: Design) -> np.ndarray:
    """b_i = B_i + sigma D_i, the weights of (14)."""
    return design.B + design.sigma * design.D


def lyapunov(x: np.ndarray, v: np.ndarray, design: Design, tree: Tree,
             masses: Models) -> float:
    """V = 1/2 sum_i s_i^T M_i(x_i) s_i / b_i + V_p, eq. (14)."""
    models = as_models(masses)
    th = swarm_theta(x, tree, design.P, design.Q, design.r)
    s = sliding_surface(v, th, design.sigma)
    if all_point_masses(models):
        m = np.array([k.mass for k in models])
        kinetic = 0.5 * float(np.sum(m / b_values(design) * np.sum(s * s, axis=1)))
    else:
        ms = np.einsum('ijk,ik->ij', mass_matrices(x, models), s)
        kinetic = 0.5 * float(np.sum(np.sum(s * ms, axis=1) / b_values(design)))
    return kinetic + potential_energy(tree.link_vectors(x), design.P, design.Q, design.r)


def closed_loop_acceleration(x: np.ndarray, v: np.ndarray, f: np.ndarray, design: Design,
                             tree: Tree, masses: Models) -> np.ndarray:
    """xddot of (1) with the law (13): M_i xddot_i + C_i xdot_i = u_i (+ f for slave 1)."""
    models = as_models(masses)
    u, _ = swarm_law(x, v, tree, design.gains())
    u = u.copy()
    u[0] += f
    if all_point_masses(models):
        return u / np.array([m.mass for m in models])[:, None]
    return np.stack([forward_acceleration(m, x[i], v[i], u[i]) for i, m in enumerate(models)])


def lyapunov_rate(x: np.ndarray, v: np.ndarray, f: np.ndarray, design: Design, tree: Tree,
                  masses: Models) -> float:
    """Exact dV/dt: sum_i (s_i^T M_i sdot_i + s_i^T Mdot_i s_i / 2) / b_i + sum_i xdot_i.theta_i
    with sdot_i = xddot_i + sigma theta_dot_i (grad_i V_p = theta_i by (3) and (7); theta_dot by
    (16)); Mdot_i from the model (not P.2), so this is the plain time derivative of (14)."""
    models = as_models(masses)
    g = design
    th = swarm_theta(x, tree, g.P, g.Q, g.r)
    s = sliding_surface(v, th, g.sigma)
    theta_dot = (theta_jacobian(x, tree, g.P, g.Q, g.r) @ v.ravel()).reshape(v.shape)
    s_dot = closed_loop_acceleration(x, v, f, design, tree, models) + g.sigma * theta_dot
    if all_point_masses(models):
        m = np.array([k.mass for k in models])
        return float(np.sum(m / b_values(design) * np.sum(s * s_dot, axis=1))
                     + np.sum(v * th))
    M = mass_matrices(x, models)
    Mdot = np.stack([m.mass_matrix_rate(x[i], v[i]) for i, m in enumerate(models)])
    power = (np.einsum('ij,ijk,ik->i', s, M, s_dot)
             + 0.5 * np.einsum('ij,ijk,ik->i', s, Mdot, s))
    return float(np.sum(power / b_values(design)) + np.sum(v * th))


def certificate_margin(x: np.ndarray, v: np.ndarray, f: np.ndarray, design: Design, tree: Tree,
                       masses: Models) -> float:
    """dV/dt + rho V - |f|^2 / (4 Gamma): (25) says it is <= 0 in the safe set."""
    return (lyapunov_rate(x, v, f, design, tree, masses)
            + design.rho * lyapunov(x, v, design, tree, masses)
            - float(np.dot(f, f)) / (4.0 * design.Gamma))


def worst_force(x: np.ndarray, v: np.ndarray, design: Design, tree: Tree) -> np.ndarray:
    """The f maximising the margin: f enters as s_1 . f / b_1 - |f|^2 / (4 Gamma), so
    f* = 2 Gamma s_1 / b_1, and the margin gains Gamma |s_1|^2 / b_1^2 (the bound (20))."""
    th = swarm_theta(x, tree, design.P, design.Q, design.r)
    s1 = sliding_surface(v[0], th[0], design.sigma)
    return 2.0 * design.Gamma * s1 / b_values(design)[0]


@dataclass(frozen=True)
class Quadratic:
    """q(s) = s^T A s + b^T s + c over the stacked sliding variables s (length Nn)."""

    A: np.ndarray
    b: np.ndarray
    c: float

    def __call__(self, s: np.ndarray) -> float:
        s = np.ravel(s)
        return float(s @ self.A @ s + self.b @ s + self.c)

    def supremum(self) -> float:
        """sup over s: +inf unless A is negative definite, else c + b^T (-A)^-1 b / 4.

        The diagonal spans many decades near r (K_i grows as 1/den^6), so A is scaled to a
        unit diagonal first (congruence keeps its inertia; Sylvester)."""
        diag = np.diag(self.A)
        if np.any(diag >= 0.0):
            return float('inf')
        scale = 1.0 / np.sqrt(-diag)
        scaled = self.A * scale[:, None] * scale[None, :]
        if np.linalg.eigvalsh(scaled)[-1] >= -1e-12:
            return float('inf')
        bs = self.b * scale
        return self.c - 0.25 * float(bs @ np.linalg.solve(scaled, bs))


def _blocks(x: np.ndarray, design: Design, tree: Tree, masses: Models):
    """Per-coordinate W = 1/b, K, D, B (length Nn); block-diagonal M(x) and the Coriolis
    matrix A_C with s^T C(x, y) theta = s^T A_C y (columns C_i(x_i, e_m) theta_i), both
    (Nn, Nn); theta (Nn), C_i(x_i, theta_i) theta_i stacked (Nn) and J_theta."""
    g = design
    models = as_models(masses)
    n, dim = x.shape
    gains = design.gains()
    K = swarm_law(x, np.zeros_like(x), tree, gains)[1]

    def per_coordinate(values: ArrayLike) -> np.ndarray:
        return np.repeat(np.asarray(values, dtype=float), dim)
    theta = swarm_theta(x, tree, g.P, g.Q, g.r)
    jac = theta_jacobian(x, tree, g.P, g.Q, g.r)
    if all_point_masses(models):
        M = np.diag(per_coordinate([m.mass for m in models]))
        coriolis, ctt = np.zeros_like(M), np.zeros(n * dim)
    else:
        M = _block_diagonal(mass_matrices(x, models))
        gam = np.stack([m.christoffel(x[i]) for i, m in enumerate(models)])  # (N, k, j, m)
        coriolis = _block_diagonal(np.einsum('ikjm,ij->ikm', gam, theta))
        ctt = np.einsum('ikjm,ij,im->ik', gam, theta, theta).ravel()
    return (per_coordinate(1.0 / b_values(design)), M, per_coordinate(K), per_coordinate(g.D),
            per_coordinate(g.B), theta.ravel(), jac, coriolis, ctt)


def _symmetric(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


def margin_quadratic(x: np.ndarray, design: Design, tree: Tree, masses: Models
                     ) -> Quadratic:
    """sup over f of ``certificate_margin`` at x, as a quadratic in s = v + sigma theta.

    With v = s - sigma theta, (13) is u = -(K + D) s + (sigma D - B) theta,
    theta_dot = J (s - sigma theta) and C(x, v) theta = A_C s - sigma C(x, theta) theta, so by
    P.2 dV/dt = sum_i s_i^T (u_i + sigma M_i theta_dot_i + sigma C_i theta_i) / b_i
    + s_1^T f / b_1 + v^T theta, and dV/dt + rho V + Gamma |s_1|^2 / b_1^2 has
      A = sym(W (-(K + D) + sigma M J + sigma A_C)) + rho W M / 2 + Gamma / b_1^2 E_1,
      b = W ((sigma D - B) theta - sigma^2 M J theta - sigma^2 C(theta) theta) + theta,
      c = -sigma |theta|^2 + rho V_p.
    """
    g = design
    W, M, K, D, B, th, jac, coriolis, ctt = _blocks(x, design, tree, masses)
    b_1 = 1.0 / W[0]
    first = np.zeros_like(W)
    first[:x.shape[1]] = g.Gamma / b_1 ** 2
    A = (_symmetric(W[:, None] * (-np.diag(K + D) + g.sigma * (M @ jac) + g.sigma * coriolis))
         + 0.5 * g.rho * W[:, None] * M + np.diag(first))
    b = W * ((g.sigma * D - B) * th - g.sigma ** 2 * (M @ (jac @ th)) - g.sigma ** 2 * ctt) + th
    vp = potential_energy(tree.link_vectors(x), g.P, g.Q, g.r)
    return Quadratic(A, b, -g.sigma * float(th @ th) + g.rho * vp)


def worst_case_margin(x: np.ndarray, design: Design, tree: Tree, masses: Models) -> float:
    """sup over every velocity and every force of ``certificate_margin`` at configuration x.

    (25) holds at x exactly when this is <= 0."""
    return margin_quadratic(x, design, tree, masses).supremum()


def mismatch_residual(x: np.ndarray, v: np.ndarray, design: Design, tree: Tree,
                      masses: Models) -> float:
    """What (15) with (19) needs the damping to cover, minus what D covers:
    sum_i sigma / b_i (s_i^T Delta_i - sum_j Lambda_ij |s_i|^2) - sum_k D_k / b_k |xdot_k|^2
    with Delta_i = M_i theta_dot_i + C_i(x_i, xdot_i) theta_i (10). D_k with Dbar_k >= 0 must
    make it <= 0 for every v."""
    models = as_models(masses)
    g = design
    b = b_values(design)
    th = swarm_theta(x, tree, g.P, g.Q, g.r)
    s = sliding_surface(v, th, g.sigma)
    theta_dot = (theta_jacobian(x, tree, g.P, g.Q, g.r) @ v.ravel()).reshape(v.shape)
    lam_sum = swarm_mismatch_sum(x, tree, design.gains())
    if all_point_masses(models):
        masses_ = np.array([m.mass for m in models])
        s_delta = masses_ * np.sum(s * theta_dot, axis=1)
    else:
        delta = (np.einsum('ijk,ik->ij', mass_matrices(x, models), theta_dot)
                 + np.einsum('ijk,ik->ij', coriolis_matrices(x, v, models), th))
        s_delta = np.sum(s * delta, axis=1)
    return float(np.sum(g.sigma / b * (s_delta - lam_sum * np.sum(s * s, axis=1)))
                 - np.sum(g.D / b * np.sum(v * v, axis=1)))


def mismatch_quadratic(x: np.ndarray, design: Design, tree: Tree, masses: Models
                       ) -> Quadratic:
    """``mismatch_residual`` at x as a quadratic in s = v + sigma theta:
    A = sym(sigma W (M J + A_C)) - sigma W Lambda - W D,
    b = -sigma^2 W (M J theta + C(theta) theta) + 2 sigma W D theta,
    c = -sigma^2 theta^T W D theta."""
    g = design
    W, M, _, D, _, th, jac, coriolis, ctt = _blocks(x, design, tree, masses)
    lam = np.repeat(swarm_mismatch_sum(x, tree, design.gains()), x.shape[1])
    A = (_symmetric(g.sigma * W[:, None] * (M @ jac + coriolis))
         - np.diag(W * (g.sigma * lam + D)))
    b = -g.sigma ** 2 * W * (M @ (jac @ th) + ctt) + 2.0 * g.sigma * W * D * th
    return Quadratic(A, b, -g.sigma ** 2 * float(th @ (W * D * th)))


def worst_case_mismatch_residual(x: np.ndarray, design: Design, tree: Tree,
                                 masses: Models) -> float:
    """sup over v of ``mismatch_residual``: the damping condition of (22) holds at x when
    this is <= 0."""
    return mismatch_quadratic(x, design, tree, masses).supremum()


def coriolis_bound_gap(x: np.ndarray, design: Design, tree: Tree, masses: Models
                       ) -> np.ndarray:
    """Per slave, how much room bound (18) leaves at x, for every s_i and every y = xdot_i
    taken independently: s_i^T C_i(x_i, y) theta_i <= alpha_i |s_i|^2 + beta_i |y|^2 with
    alpha_i = sum_j c_i^2 P^2 (r^2+Q)^2 |x_ij|^2 / (2 zeta_i den^4), beta_i = 2 zeta_i deg_i
    holds exactly when ||A_C,i||_2^2 <= 4 alpha_i beta_i (A_C,i: columns C_i(x_i, e_m) theta_i).
    Returns 4 alpha_i beta_i - ||A_C,i||_2^2 (>= 0: (18) holds at x)."""
    g = design
    models = as_models(masses)
    theta = swarm_theta(x, tree, g.P, g.Q, g.r)
    e = tree.edge_array
    x_e = x[e[:, 0]] - x[e[:, 1]]
    d2 = np.einsum('ij,ij->i', x_e, x_e)
    den = g.r * g.r - d2 + g.Q
    per_link = (g.P * (g.r * g.r + g.Q)) ** 2 * d2 / den ** 4
    link_sum = (np.bincount(e[:, 0], weights=per_link, minlength=x.shape[0])
                + np.bincount(e[:, 1], weights=per_link, minlength=x.shape[0]))
    alpha = g.c ** 2 * link_sum / (2.0 * g.zeta)
    beta = 2.0 * g.zeta * tree.degrees
    gap = np.zeros(x.shape[0])
    for i, m in enumerate(models):
        a_c = np.einsum('kjm,j->km', m.christoffel(x[i]), theta[i])
        gap[i] = 4.0 * alpha[i] * beta[i] - np.linalg.norm(a_c, 2) ** 2
    return gap

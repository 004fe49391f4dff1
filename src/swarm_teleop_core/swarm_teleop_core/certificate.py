"""The Lyapunov certificate behind Theorem 1, evaluated exactly for point-mass slaves.

Theorem 1 rests on (25): along the closed loop (1) + (13),
dV/dt <= -rho V + |f|^2 / (4 Gamma) with V of (14), whatever the operator force f. This module
computes dV/dt exactly (M_i = m_i I, C_i = 0, so (1) is m_i xddot_i = u_i + f on slave 1) and,
at a configuration x, its worst case over every velocity and every force: at fixed x the
margin is a quadratic in the velocities, so its supremum is found in closed form.

It is a check of a design, used by the tests and the ``design`` report; the controller never
needs it.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from .design import Design
from .graph import Tree
from .law import potential_energy, sliding_surface, swarm_law, swarm_mismatch_sum, swarm_theta, \
    theta_jacobian


def b_values(design: Design) -> np.ndarray:
    """b_i = B_i + sigma D_i, the weights of (14)."""
    return design.B + design.sigma * design.D


def lyapunov(x: np.ndarray, v: np.ndarray, design: Design, tree: Tree,
             masses: np.ndarray) -> float:
    """V = 1/2 sum_i m_i / b_i |s_i|^2 + V_p, eq. (14) with M_i = m_i I."""
    th = swarm_theta(x, tree, design.P, design.Q, design.r)
    s = sliding_surface(v, th, design.sigma)
    kinetic = 0.5 * float(np.sum(masses / b_values(design) * np.sum(s * s, axis=1)))
    return kinetic + potential_energy(tree.link_vectors(x), design.P, design.Q, design.r)


def closed_loop_acceleration(x: np.ndarray, v: np.ndarray, f: np.ndarray, design: Design,
                             tree: Tree, masses: np.ndarray) -> np.ndarray:
    """xddot of (1) with the law (13): m_i xddot_i = u_i (+ f for slave 1)."""
    u, _ = swarm_law(x, v, tree, design.gains())
    u = u.copy()
    u[0] += f
    return u / masses[:, None]


def lyapunov_rate(x: np.ndarray, v: np.ndarray, f: np.ndarray, design: Design, tree: Tree,
                  masses: np.ndarray) -> float:
    """Exact dV/dt: sum_i m_i / b_i s_i . (xddot_i + sigma theta_dot_i) + sum_i xdot_i . theta_i
    (grad_i V_p = theta_i by (3) and (7); theta_dot by (16))."""
    g = design
    th = swarm_theta(x, tree, g.P, g.Q, g.r)
    s = sliding_surface(v, th, g.sigma)
    theta_dot = (theta_jacobian(x, tree, g.P, g.Q, g.r) @ v.ravel()).reshape(v.shape)
    s_dot = closed_loop_acceleration(x, v, f, design, tree, masses) + g.sigma * theta_dot
    return float(np.sum(masses / b_values(design) * np.sum(s * s_dot, axis=1))
                 + np.sum(v * th))


def certificate_margin(x: np.ndarray, v: np.ndarray, f: np.ndarray, design: Design, tree: Tree,
                       masses: np.ndarray) -> float:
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


def _blocks(x: np.ndarray, design: Design, tree: Tree, masses: np.ndarray):
    """Per-coordinate diagonals W = 1/b, M, K, D, B (length Nn), theta (Nn) and J_theta."""
    g = design
    dim = x.shape[1]
    gains = design.gains()
    K = swarm_law(x, np.zeros_like(x), tree, gains)[1]

    def per_coordinate(values: np.ndarray) -> np.ndarray:
        return np.repeat(np.asarray(values, dtype=float), dim)
    th = swarm_theta(x, tree, g.P, g.Q, g.r).ravel()
    jac = theta_jacobian(x, tree, g.P, g.Q, g.r)
    return (per_coordinate(1.0 / b_values(design)), per_coordinate(masses), per_coordinate(K),
            per_coordinate(g.D), per_coordinate(g.B), th, jac)


def _symmetric(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


def margin_quadratic(x: np.ndarray, design: Design, tree: Tree, masses: np.ndarray
                     ) -> Quadratic:
    """sup over f of ``certificate_margin`` at x, as a quadratic in s = v + sigma theta.

    With v = s - sigma theta, (13) is u = -(K + D) s + (sigma D - B) theta and
    theta_dot = J (s - sigma theta), so dV/dt + rho V + Gamma |s_1|^2 / b_1^2 has
      A = sym(W (-(K + D) + sigma M J)) + rho W M / 2 + Gamma / b_1^2 E_1,
      b = W ((sigma D - B) theta - sigma^2 M J theta) + theta,
      c = -sigma |theta|^2 + rho V_p.
    """
    g = design
    W, M, K, D, B, th, jac = _blocks(x, design, tree, masses)
    b_1 = 1.0 / W[0]
    first = np.zeros_like(W)
    first[:x.shape[1]] = g.Gamma / b_1 ** 2
    A = (_symmetric(W[:, None] * (-np.diag(K + D) + g.sigma * M[:, None] * jac))
         + np.diag(0.5 * g.rho * W * M + first))
    b = W * ((g.sigma * D - B) * th - g.sigma ** 2 * M * (jac @ th)) + th
    vp = potential_energy(tree.link_vectors(x), g.P, g.Q, g.r)
    return Quadratic(A, b, -g.sigma * float(th @ th) + g.rho * vp)


def worst_case_margin(x: np.ndarray, design: Design, tree: Tree, masses: np.ndarray) -> float:
    """sup over every velocity and every force of ``certificate_margin`` at configuration x.

    (25) holds at x exactly when this is <= 0."""
    return margin_quadratic(x, design, tree, masses).supremum()


def mismatch_residual(x: np.ndarray, v: np.ndarray, design: Design, tree: Tree,
                      masses: np.ndarray) -> float:
    """What (15) with (19) needs the damping to cover, minus what D covers:
    sum_i sigma / b_i (s_i^T Delta_i - sum_j Lambda_ij |s_i|^2) - sum_k D_k / b_k |xdot_k|^2
    with Delta_i = m_i theta_dot_i (10). D_k with Dbar_k >= 0 must make it <= 0 for every v."""
    g = design
    b = b_values(design)
    th = swarm_theta(x, tree, g.P, g.Q, g.r)
    s = sliding_surface(v, th, g.sigma)
    theta_dot = (theta_jacobian(x, tree, g.P, g.Q, g.r) @ v.ravel()).reshape(v.shape)
    lam_sum = swarm_mismatch_sum(x, tree, design.gains())
    s_delta = masses * np.sum(s * theta_dot, axis=1)
    return float(np.sum(g.sigma / b * (s_delta - lam_sum * np.sum(s * s, axis=1)))
                 - np.sum(g.D / b * np.sum(v * v, axis=1)))


def mismatch_quadratic(x: np.ndarray, design: Design, tree: Tree, masses: np.ndarray
                       ) -> Quadratic:
    """``mismatch_residual`` at x as a quadratic in s = v + sigma theta:
    A = sym(sigma W M J) - sigma W Lambda - W D, b = -sigma^2 W M J theta + 2 sigma W D theta,
    c = -sigma^2 theta^T W D theta."""
    g = design
    W, M, _, D, _, th, jac = _blocks(x, design, tree, masses)
    lam = np.repeat(swarm_mismatch_sum(x, tree, design.gains()), x.shape[1])
    A = _symmetric(g.sigma * W[:, None] * M[:, None] * jac) - np.diag(W * (g.sigma * lam + D))
    b = -g.sigma ** 2 * W * M * (jac @ th) + 2.0 * g.sigma * W * D * th
    return Quadratic(A, b, -g.sigma ** 2 * float(th @ (W * D * th)))


def worst_case_mismatch_residual(x: np.ndarray, design: Design, tree: Tree,
                                 masses: np.ndarray) -> float:
    """sup over v of ``mismatch_residual``: the damping condition of (22) holds at x when
    this is <= 0."""
    return mismatch_quadratic(x, design, tree, masses).supremum()

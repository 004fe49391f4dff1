"""The paper's distributed law, one vectorised function per quantity.

Notation follows the paper: x_ij = x_i - x_j, r the communication radius, P and Q the barrier
constants of (2). Arrays of link vectors have shape (..., n).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import overload, TypeAlias

import numpy as np

from .graph import Tree

# a per-slave quantity: one value per slave (an array) or one slave's (a float); broadcast
PerSlave: TypeAlias = 'np.ndarray | float'


def _squared_norm(x_ij: np.ndarray) -> np.ndarray:
    return np.einsum('...k,...k->...', x_ij, x_ij)


def psi(x_ij: np.ndarray, P: float, Q: float, r: float) -> np.ndarray:
    """Link potential psi(||x_ij||) = P ||x_ij||^2 / (r^2 - ||x_ij||^2 + Q), eq. (2)."""
    d2 = _squared_norm(np.asarray(x_ij, dtype=float))
    return P * d2 / (r * r - d2 + Q)


def psi_max(P: float, Q: float, r: float) -> float:
    """psi at ||x_ij|| = r: P r^2 / Q (Proposition 1)."""
    return P * r * r / Q


def potential_energy(link_vectors: np.ndarray, P: float, Q: float, r: float) -> float:
    """V_p = 1/2 sum_i sum_{j in N_i(0)} psi = sum over tree edges of psi, eq. (3)."""
    return float(np.sum(psi(link_vectors, P, Q, r)))


def link_weight(x_ij: np.ndarray, P: float, Q: float, r: float) -> np.ndarray:
    """a_ij = 2 P (r^2 + Q) / (r^2 - ||x_ij||^2 + Q)^2, the scalar factor of (8) (Lemma 1)."""
    return _link_weight(_squared_norm(np.asarray(x_ij, dtype=float)), P, Q, r)


def _link_weight(d2: np.ndarray, P: float, Q: float, r: float) -> np.ndarray:
    """a_ij of (8) from ||x_ij||^2."""
    return 2.0 * P * (r * r + Q) / (r * r - d2 + Q) ** 2


def grad_psi(x_ij: np.ndarray, P: float, Q: float, r: float) -> np.ndarray:
    """Gradient of psi(||x_ij||) with respect to x_i, eq. (8)."""
    x_ij = np.asarray(x_ij, dtype=float)
    return link_weight(x_ij, P, Q, r)[..., None] * x_ij


def theta(x_i: np.ndarray, x_neighbours: np.ndarray, P: float, Q: float, r: float) -> np.ndarray:
    """theta_i = sum over j in N_i(0) of grad_i psi(||x_ij||), eq. (7).

    ``x_neighbours`` has shape (k, n), one row per (available) initial neighbour.
    """
    x_ij = np.asarray(x_i, dtype=float)[None, :] - np.asarray(x_neighbours, dtype=float)
    return grad_psi(x_ij, P, Q, r).sum(axis=0)


def sliding_surface(xdot_i: np.ndarray, theta_i: np.ndarray, sigma: float) -> np.ndarray:
    """s_i = xdot_i + sigma theta_i, eq. (6)."""
    return np.asarray(xdot_i, dtype=float) + sigma * np.asarray(theta_i, dtype=float)


def mismatch_gain(x_ij: np.ndarray, lambda2_i: float, c_i: float, eta_i: float,
                  gamma_i: float, zeta_i: float, P: float, Q: float, r: float) -> np.ndarray:
    """Lambda_ij(t) of (19), one value per link vector (the bound on s_i^T Delta_i)."""
    return _mismatch_gain(_squared_norm(np.asarray(x_ij, dtype=float)), lambda2_i, c_i, eta_i,
                          gamma_i, zeta_i, P, Q, r)


def _mismatch_gain(d2: np.ndarray, lambda2_i: float, c_i: float, eta_i: float,
                   gamma_i: float, zeta_i: float, P: float, Q: float, r: float) -> np.ndarray:
    """Lambda_ij of (19) from ||x_ij||^2."""
    den = r * r - d2 + Q
    den4 = (den * den) ** 2
    scale = (P * (r * r + Q)) ** 2
    return (16.0 * lambda2_i ** 2 * scale * d2 ** 2 / (eta_i * den4 * den * den)
            + lambda2_i ** 2 * scale / (gamma_i * den4)
            + c_i ** 2 * scale * d2 / (2.0 * zeta_i * den4))


@overload
def coupling_gain(lambda_sum: np.ndarray, sigma: float, rho: float, lambda2_i: PerSlave,
                  Gamma_i: PerSlave, b_1: float, K_margin: PerSlave = ...,
                  printed_22: bool = ...) -> np.ndarray: ...


@overload
def coupling_gain(lambda_sum: float, sigma: float, rho: float, lambda2_i: float,
                  Gamma_i: float, b_1: float, K_margin: float = ...,
                  printed_22: bool = ...) -> float: ...


def coupling_gain(lambda_sum: PerSlave, sigma: float, rho: float, lambda2_i: PerSlave,
                  Gamma_i: PerSlave, b_1: float, K_margin: PerSlave = 0.0,
                  printed_22: bool = False) -> PerSlave:
    """Smallest K_i(t) meeting (24) through (22), plus a non-negative margin.

    Kbar_i = K_i - sigma sum_j Lambda_ij - Gamma_i / b_1 >= rho lambda_i2 / 2, so
    K_i = sigma sum_j Lambda_ij + Gamma_i / b_1 + rho lambda_i2 / 2 + K_margin,
    with b_1 = B_1 + sigma D_1 and Gamma_i = Gamma for slave 1, 0 otherwise.

    Erratum: (22) prints Gamma_i / b_1^2. (20) bounds s_1^T f / b_1 by
    |f|^2 / (4 Gamma) + Gamma |s_1|^2 / b_1^2 and (21) writes that term as Kbar_1 |s_1|^2 / b_1,
    so the proof needs Gamma_i / b_1 (README, "Errata to (22)"). ``printed_22=True`` gives
    the printed form, for comparison only.
    """
    gamma_term = Gamma_i / b_1 ** 2 if printed_22 else Gamma_i / b_1
    return sigma * lambda_sum + gamma_term + 0.5 * rho * lambda2_i + K_margin


def control(K_i: PerSlave, s_i: np.ndarray, xdot_i: np.ndarray, theta_i: np.ndarray,
            D_i: PerSlave, B_i: PerSlave) -> np.ndarray:
    """u_i = -K_i(t) s_i - D_i xdot_i - B_i theta_i, eq. (13) (K, D, B broadcast per slave)."""
    K_i, D_i, B_i = (np.asarray(v, dtype=float)[..., None] for v in (K_i, D_i, B_i))
    return -K_i * s_i - D_i * np.asarray(xdot_i) - B_i * theta_i


@dataclass(frozen=True)
class SlaveGains:
    """Everything slave i needs to run (13) with its own K_i(t) update; nothing global."""

    P: float
    Q: float
    r: float
    sigma: float
    rho: float
    lambda2: float
    c: float
    eta: float
    gamma: float
    zeta: float
    B: float
    D: float
    Gamma_i: float
    b_1: float
    K_margin: float = 0.0
    printed_22: bool = False


@dataclass(frozen=True)
class SlaveCommand:
    """Output of one slave's law step."""

    force: np.ndarray
    K: float
    s: np.ndarray
    theta: np.ndarray


def slave_law(own_position: np.ndarray, own_velocity: np.ndarray,
              neighbour_positions: np.ndarray, gains: SlaveGains) -> SlaveCommand:
    """One slave's control step from ONLY its own state and its initial neighbours' positions.

    ``neighbour_positions`` (k, n) holds the neighbours currently available (k may be 0).
    """
    x_i = np.asarray(own_position, dtype=float)
    xdot_i = np.asarray(own_velocity, dtype=float)
    x_nb = np.asarray(neighbour_positions, dtype=float).reshape(-1, x_i.shape[0])
    g = gains
    # the equations below, with ||x_ij||^2 computed once for (7), (8) and (19): this runs
    # once per slave per step, where numpy's per-call cost is most of the time
    x_ij = x_i[None, :] - x_nb
    d2 = _squared_norm(x_ij)
    theta_i = _link_weight(d2, g.P, g.Q, g.r) @ x_ij  # (7) with (8)
    s_i = xdot_i + g.sigma * theta_i  # (6)
    lam = float(_mismatch_gain(d2, g.lambda2, g.c, g.eta, g.gamma, g.zeta, g.P, g.Q,
                               g.r).sum())  # (19)
    K_i = coupling_gain(lam, g.sigma, g.rho, g.lambda2, g.Gamma_i, g.b_1, g.K_margin,
                        g.printed_22)  # (22)-(24), floats
    u_i = -K_i * s_i - g.D * xdot_i - g.B * theta_i  # (13)
    return SlaveCommand(force=u_i, K=float(K_i), s=s_i, theta=theta_i)


@dataclass(frozen=True)
class SwarmGains:
    """Per-slave arrays of the gains, for vectorised whole-swarm evaluation (simulation)."""

    P: float
    Q: float
    r: float
    sigma: float
    rho: float
    lambda2: np.ndarray
    c: np.ndarray
    eta: np.ndarray
    gamma: np.ndarray
    zeta: np.ndarray
    B: np.ndarray
    D: np.ndarray
    Gamma_i: np.ndarray
    b_1: float
    K_margin: np.ndarray
    printed_22: bool = False

    def slave(self, i: int) -> SlaveGains:
        """Gains of slave i (0-based)."""
        return SlaveGains(P=self.P, Q=self.Q, r=self.r, sigma=self.sigma, rho=self.rho,
                          lambda2=float(self.lambda2[i]), c=float(self.c[i]),
                          eta=float(self.eta[i]), gamma=float(self.gamma[i]),
                          zeta=float(self.zeta[i]), B=float(self.B[i]), D=float(self.D[i]),
                          Gamma_i=float(self.Gamma_i[i]), b_1=self.b_1,
                          K_margin=float(self.K_margin[i]), printed_22=self.printed_22)


def directed_links(positions: np.ndarray, tree: Tree,
                   neighbour_positions: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(owner, x_ij) for every directed tree link: each slave's own position minus the position
    it holds of its neighbour (``neighbour_positions``, e.g. relays that arrive late; default
    ``positions``). Edge k gives rows k (head's view) and k + N - 1 (tail's view)."""
    e = tree.edge_array
    nb = positions if neighbour_positions is None else neighbour_positions
    owner = np.concatenate([e[:, 0], e[:, 1]])
    other = np.concatenate([e[:, 1], e[:, 0]])
    return owner, positions[owner] - nb[other]


def swarm_theta(positions: np.ndarray, tree: Tree, P: float, Q: float, r: float,
                neighbour_positions: np.ndarray | None = None) -> np.ndarray:
    """theta_i (7) for every slave at once, shape (N, n), each from its own view of its links."""
    owner, x_ij = directed_links(positions, tree, neighbour_positions)
    out = np.zeros_like(positions, dtype=float)
    np.add.at(out, owner, grad_psi(x_ij, P, Q, r))
    return out


def theta_jacobian(positions: np.ndarray, tree: Tree, P: float, Q: float, r: float
                   ) -> np.ndarray:
    """d theta / d x of (7), shape (Nn, Nn); theta_dot = J xdot is (16).

    Block of link (i, j): d(a_ij x_ij)/dx_i = a_ij I + 8 P (r^2 + Q) / den^3 x_ij x_ij^T,
    entered +block at (i, i) and (j, j), -block at (i, j) and (j, i).
    """
    n_nodes, dim = positions.shape
    e = tree.edge_array
    x_e = positions[e[:, 0]] - positions[e[:, 1]]
    den = r * r - _squared_norm(x_e) + Q
    blocks = (link_weight(x_e, P, Q, r)[:, None, None] * np.eye(dim)
              + (8.0 * P * (r * r + Q) / den ** 3)[:, None, None]
              * np.einsum('ki,kj->kij', x_e, x_e))
    jac = np.zeros((n_nodes, dim, n_nodes, dim))
    by_node_pair = jac.transpose(0, 2, 1, 3)  # a view: (i, j, a, b) is jac[i, a, j, b]
    for rows, cols, sign in ((e[:, 0], e[:, 0], 1.0), (e[:, 1], e[:, 1], 1.0),
                             (e[:, 0], e[:, 1], -1.0), (e[:, 1], e[:, 0], -1.0)):
        np.add.at(by_node_pair, (rows, cols), sign * blocks)
    return jac.reshape(n_nodes * dim, n_nodes * dim)


def swarm_mismatch_sum(positions: np.ndarray, tree: Tree, gains: SwarmGains,
                       neighbour_positions: np.ndarray | None = None) -> np.ndarray:
    """sum over j in N_i(0) of Lambda_ij(t) (19), for every slave at once."""
    owner, x_ij = directed_links(positions, tree, neighbour_positions)
    g = gains
    lam = mismatch_gain(x_ij, g.lambda2[owner], g.c[owner], g.eta[owner], g.gamma[owner],
                        g.zeta[owner], g.P, g.Q, g.r)
    return np.bincount(owner, weights=lam, minlength=positions.shape[0])


def swarm_coupling_gain(positions: np.ndarray, tree: Tree, gains: SwarmGains,
                        neighbour_positions: np.ndarray | None = None) -> np.ndarray:
    """K_i(t) of (22)/(24) for every slave at once."""
    g = gains
    lam_sum = swarm_mismatch_sum(positions, tree, gains, neighbour_positions)
    return coupling_gain(lam_sum, g.sigma, g.rho, g.lambda2, g.Gamma_i, g.b_1, g.K_margin,
                         g.printed_22)


def swarm_law(positions: np.ndarray, velocities: np.ndarray, tree: Tree, gains: SwarmGains,
              neighbour_positions: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(u, K): the law (13) evaluated for every slave, each with the neighbour positions it
    holds (``neighbour_positions``, default the current ones)."""
    th = swarm_theta(positions, tree, gains.P, gains.Q, gains.r, neighbour_positions)
    K = swarm_coupling_gain(positions, tree, gains, neighbour_positions)
    s = sliding_surface(velocities, th, gains.sigma)
    return control(K, s, velocities, th, gains.D, gains.B), K

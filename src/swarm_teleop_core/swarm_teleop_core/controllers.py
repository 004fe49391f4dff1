"""The proposed law and the baselines, as per-slave and whole-swarm controllers.

- ``tree_connectivity``: the paper's law (13) with K_i(t) from (22)/(24).
- ``fixed_gain``: the same law with K_i frozen at K_i(0) (no distance-dependent update).
- ``linear_consensus``: u_i = -k_p sum_j (x_i - x_j) - k_d xdot_i, with k_p and k_d matched to
  the proposed law's coupling stiffness and damping at x(0) (means over the slaves). It has no
  coupling gain K_i: its commands report K = NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from .design import Design
from .graph import Tree
from .law import SlaveCommand, control, grad_psi, link_weight, sliding_surface, \
    slave_law, swarm_law, swarm_theta

CONTROLLERS = ('tree_connectivity', 'fixed_gain', 'linear_consensus')


class SwarmController(Protocol):
    """(x, v[, neighbour positions]) -> (u, K) of the whole swarm: each slave sees its own
    x_i, v_i and the positions it holds of its neighbours (late relays: older than x); None
    (or left out) means x itself."""

    def __call__(self, x: np.ndarray, v: np.ndarray, nb: np.ndarray | None = None, /
                 ) -> tuple[np.ndarray, np.ndarray]: ...


SlaveController = Callable[[np.ndarray, np.ndarray, np.ndarray], SlaveCommand]


@dataclass(frozen=True)
class ConsensusGains:
    """Gains of the linear consensus baseline."""

    k_p: float
    k_d: float


def consensus_gains(design: Design, tree: Tree, positions: np.ndarray) -> ConsensusGains:
    """k_p, k_d with the proposed law's stiffness at x(0): (sigma K_i + B_i) a_ij and K_i + D_i."""
    e = tree.edge_array
    a = link_weight(tree.link_vectors(positions), design.P, design.Q, design.r)
    coupling = design.sigma * design.K0 + design.B
    springs = np.concatenate([coupling[e[:, 0]] * a, coupling[e[:, 1]] * a])
    return ConsensusGains(k_p=float(np.mean(springs)), k_d=float(np.mean(design.K0 + design.D)))


def _check(name: str) -> None:
    if name not in CONTROLLERS:
        raise ValueError(f'unknown controller {name!r} (choose from {", ".join(CONTROLLERS)})')


def swarm_controller(name: str, design: Design, tree: Tree, positions0: np.ndarray
                     ) -> SwarmController:
    """Whole-swarm controller (x, v) -> (u, K) for offline simulation."""
    _check(name)
    gains = design.gains()
    if name == 'tree_connectivity':
        def proposed(x: np.ndarray, v: np.ndarray, nb: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
            return swarm_law(x, v, tree, gains, nb)
        return proposed
    if name == 'fixed_gain':
        K0 = design.K0.copy()

        def fixed(x: np.ndarray, v: np.ndarray, nb: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
            th = swarm_theta(x, tree, gains.P, gains.Q, gains.r, nb)
            return control(K0, sliding_surface(v, th, gains.sigma), v, th, gains.D, gains.B), K0
        return fixed
    cg = consensus_gains(design, tree, positions0)
    degree = tree.degrees[:, None]
    adjacency = np.diag(tree.degrees) - tree.laplacian
    no_gain = np.full(tree.n_nodes, np.nan)

    def consensus(x: np.ndarray, v: np.ndarray, nb: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        held = x if nb is None else nb
        return -cg.k_p * (degree * x - adjacency @ held) - cg.k_d * v, no_gain
    return consensus


def slave_controller(name: str, design: Design, tree: Tree, positions0: np.ndarray, slave: int
                     ) -> SlaveController:
    """Controller of one slave (0-based id): (x_i, xdot_i, neighbour positions) -> command."""
    _check(name)
    gains = design.gains().slave(slave)
    if name == 'tree_connectivity':
        return lambda x, v, nb: slave_law(x, v, nb, gains)
    if name == 'fixed_gain':
        K0 = float(design.K0[slave])

        def fixed(x: np.ndarray, v: np.ndarray, nb: np.ndarray) -> SlaveCommand:
            nb = np.asarray(nb, dtype=float).reshape(-1, x.shape[0])
            th = grad_psi(x[None, :] - nb, gains.P, gains.Q, gains.r).sum(axis=0)
            s = sliding_surface(v, th, gains.sigma)
            return SlaveCommand(control(K0, s, v, th, gains.D, gains.B), K0, s, th)
        return fixed
    cg = consensus_gains(design, tree, positions0)

    def consensus(x: np.ndarray, v: np.ndarray, nb: np.ndarray) -> SlaveCommand:
        nb = np.asarray(nb, dtype=float).reshape(-1, x.shape[0])
        coupling = (x[None, :] - nb).sum(axis=0)
        force = -cg.k_p * coupling - cg.k_d * np.asarray(v, dtype=float)
        return SlaveCommand(force, float('nan'), np.asarray(v, dtype=float), coupling)
    return consensus

"""The initial interaction tree G(0): neighbours, Laplacian, incidence and edge Laplacian."""

from __future__ import annotations

from functools import cached_property
from typing import Iterable, Sequence

import numpy as np


class TreeError(ValueError):
    """The edge list is not a spanning tree of the slaves."""


class Tree:
    """A spanning tree on slaves 0..N-1; edge k is oriented head ``i`` -> tail ``j``."""

    def __init__(self, n_nodes: int, edges: Iterable[tuple[int, int]]) -> None:
        self.n_nodes = int(n_nodes)
        self.edges: tuple[tuple[int, int], ...] = tuple((int(i), int(j)) for i, j in edges)
        _check_spanning_tree(self.n_nodes, self.edges)

    def __repr__(self) -> str:
        pairs = ', '.join(f'{i + 1}-{j + 1}' for i, j in self.edges)
        return f'Tree(n={self.n_nodes}, edges=[{pairs}])'

    @cached_property
    def edge_array(self) -> np.ndarray:
        """Edges as an (N-1, 2) integer array of (head, tail)."""
        return np.array(self.edges, dtype=int).reshape(-1, 2)

    @cached_property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """N_i(0) for every slave, sorted."""
        lists: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for i, j in self.edges:
            lists[i].append(j)
            lists[j].append(i)
        return tuple(tuple(sorted(n)) for n in lists)

    @cached_property
    def degrees(self) -> np.ndarray:
        return np.array([len(n) for n in self.neighbours], dtype=int)

    @cached_property
    def incidence(self) -> np.ndarray:
        """Incidence matrix D (N x N-1): +1 at the head of each edge, -1 at its tail."""
        matrix = np.zeros((self.n_nodes, len(self.edges)))
        for k, (i, j) in enumerate(self.edges):
            matrix[i, k] = 1.0
            matrix[j, k] = -1.0
        return matrix

    @cached_property
    def laplacian(self) -> np.ndarray:
        """Unweighted Laplacian Lbar = D D^T (L.3 with W = I)."""
        return self.incidence @ self.incidence.T

    @cached_property
    def edge_laplacian(self) -> np.ndarray:
        """Edge Laplacian L_e = D^T D ((N-1) x (N-1))."""
        return self.incidence.T @ self.incidence

    @cached_property
    def algebraic_connectivity(self) -> float:
        """lambda_L: second-smallest eigenvalue of Lbar (L.1), = smallest of L_e (L.2)."""
        return float(np.linalg.eigvalsh(self.laplacian)[1])

    @cached_property
    def max_edge_laplacian_eigenvalue(self) -> float:
        """lambda_L-bar of the Corollary: largest eigenvalue of L_e."""
        return float(np.linalg.eigvalsh(self.edge_laplacian)[-1])

    def link_vectors(self, positions: np.ndarray) -> np.ndarray:
        """x_ij = x_i - x_j for every edge, shape (N-1, n)."""
        e = self.edge_array
        return positions[e[:, 0]] - positions[e[:, 1]]

    def link_lengths(self, positions: np.ndarray) -> np.ndarray:
        """||x_ij|| for every edge."""
        return np.linalg.norm(self.link_vectors(np.asarray(positions, dtype=float)), axis=-1)

    def link_rates(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """d||x_ij||/dt = x_ij . xdot_ij / ||x_ij|| for every edge (0 for coincident ends)."""
        x_e = self.link_vectors(np.asarray(positions, dtype=float))
        v_e = self.link_vectors(np.asarray(velocities, dtype=float))
        lengths = np.linalg.norm(x_e, axis=-1)
        dots = np.einsum('...k,...k->...', x_e, v_e)
        return np.divide(dots, lengths, out=np.zeros_like(dots), where=lengths > 0)


def spanning_tree_problems(n_nodes: int, edges: Sequence[tuple[int, int]]) -> list[str]:
    """Every reason the 0-based edge list is not a spanning tree of nodes 0..n-1, each found
    independently (an unknown id, a self-loop or a repeated edge is reported and left out of
    the cycle and connectivity checks, so it hides neither)."""
    problems: list[str] = []
    seen: set[frozenset[int]] = set()
    usable = []
    for i, j in edges:
        if not (0 <= i < n_nodes and 0 <= j < n_nodes):
            bad = i if not 0 <= i < n_nodes else j
            problems.append(f'edge {i + 1}-{j + 1} names unknown slave {bad + 1} '
                            f'(ids are 1..{n_nodes})')
        elif i == j:
            problems.append(f'edge {i + 1}-{j + 1} is a self-loop')
        elif frozenset((i, j)) in seen:
            problems.append(f'edge {i + 1}-{j + 1} is listed twice')
        else:
            seen.add(frozenset((i, j)))
            usable.append((i, j))
    parent = list(range(n_nodes))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for i, j in usable:
        ri, rj = root(i), root(j)
        if ri == rj:
            problems.append(f'edge {i + 1}-{j + 1} closes a cycle: the tree must have no '
                            'cycles')
        else:
            parent[ri] = rj
    components = len({root(k) for k in range(n_nodes)})
    if components > 1:
        apart = [k + 1 for k in range(n_nodes) if root(k) != root(0)]
        problems.append(f'{len(edges)} edges leave the {n_nodes} slaves in {components} '
                        f'disconnected parts (not connected to slave 1: '
                        f'{", ".join(map(str, apart))}): a spanning tree needs {n_nodes - 1} '
                        'edges joining every slave')
    elif len(edges) != n_nodes - 1 and not problems:
        problems.append(f'{len(edges)} edges: a spanning tree of {n_nodes} slaves has '
                        f'{n_nodes - 1}')
    return problems


def _check_spanning_tree(n_nodes: int, edges: tuple[tuple[int, int], ...]) -> None:
    problems = spanning_tree_problems(n_nodes, edges)
    if problems:
        raise TreeError('; '.join(problems))

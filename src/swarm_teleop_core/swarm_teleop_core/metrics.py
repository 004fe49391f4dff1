"""Run metrics computed from sampled positions (shared by the runner and MCAP re-analysis)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .graph import Tree
from .law import psi


def link_lengths(positions: np.ndarray, tree: Tree) -> np.ndarray:
    """||x_ij(t)|| for samples (T, N, n) -> (T, N-1)."""
    e = tree.edge_array
    return np.linalg.norm(positions[:, e[:, 0]] - positions[:, e[:, 1]], axis=-1)


def potential_series(positions: np.ndarray, tree: Tree, P: float, Q: float, r: float
                     ) -> np.ndarray:
    """V_p(t) of (3) for samples (T, N, n); inf once a link reaches r - Q... (outside (2))."""
    e = tree.edge_array
    x_e = positions[:, e[:, 0]] - positions[:, e[:, 1]]
    values = psi(x_e, P, Q, r)
    d = np.linalg.norm(x_e, axis=-1)
    values = np.where(d < r, values, np.inf)  # the barrier is only meaningful below r
    return values.sum(axis=-1)


def centroid_displacement(positions: np.ndarray) -> np.ndarray:
    """Centroid at the end minus centroid at the start."""
    return positions[-1].mean(axis=0) - positions[0].mean(axis=0)


def displacement_along(positions: np.ndarray, direction: np.ndarray) -> float:
    """Centroid displacement projected on a direction (e.g. the operator force)."""
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        return 0.0
    return float(centroid_displacement(positions) @ (np.asarray(direction) / norm))


def push_direction(forces: np.ndarray) -> np.ndarray:
    """Mean direction of the operator force over a run (zero if it never pushed)."""
    total = np.asarray(forces, dtype=float).sum(axis=0)
    norm = float(np.linalg.norm(total))
    return total / norm if norm > 0 else np.zeros_like(total)


def link_report(positions: np.ndarray, tree: Tree, r: float) -> dict[str, Any]:
    """Per-link and overall connectivity figures of a run."""
    lengths = link_lengths(positions, tree)
    finite = np.where(np.isfinite(lengths), lengths, np.inf)
    max_d = finite.max(axis=0)
    links = [{'i': i + 1, 'j': j + 1, 'max_distance': float(m), 'min_margin': float(r - m),
              'broken': bool(m >= r)} for (i, j), m in zip(tree.edges, max_d)]
    last = positions[-1]
    e = tree.edge_array
    return {
        'connectivity_preserved': bool(np.all(max_d < r)),
        'links': links,
        'max_link_distance': float(max_d.max()),
        'min_margin': float(r - max_d.max()),
        'sync_error_final': float(np.linalg.norm(last[e[:, 0]] - last[e[:, 1]], axis=-1).max()),
    }

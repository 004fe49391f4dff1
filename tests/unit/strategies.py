"""Hypothesis strategies: random trees, positions satisfying Assumption 1, masses."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st
import numpy as np


@st.composite
def tree_scenarios(draw: Any, min_n: int = 2, max_n: int = 10, dims: tuple[int, ...] = (2, 3),
                   max_link_fraction: float = 1.0) -> dict[str, Any]:
    """A scenario mapping with a random spanning tree whose links are < r - epsilon."""
    n = draw(st.integers(min_n, max_n))
    dim = draw(st.sampled_from(dims))
    radius = draw(st.floats(0.5, 3.0))
    epsilon = draw(st.floats(0.1, 0.4)) * radius
    parents = [draw(st.integers(0, k - 1)) for k in range(1, n)]
    seed = draw(st.integers(0, 2 ** 31 - 1))
    rng = np.random.default_rng(seed)
    positions = np.zeros((n, dim))
    for k, parent in enumerate(parents, start=1):
        direction = rng.normal(size=dim)
        direction /= np.linalg.norm(direction)
        length = rng.uniform(0.05, 0.98 * max_link_fraction) * (radius - epsilon)
        positions[k] = positions[parent] + length * direction
    masses = rng.uniform(0.3, 3.0, size=n)
    f_bar = draw(st.floats(0.5, 10.0))
    return {
        'name': 'random', 'dim': dim, 'radius': radius, 'epsilon': epsilon,
        'slaves': [{'mass': float(m), 'position': [float(v) for v in p]}
                   for m, p in zip(masses, positions)],
        'tree': [[parent + 1, k + 1] for k, parent in enumerate(parents, start=1)],
        'operator': {'f_bar': f_bar,
                     'profile': [{'until': 4.0, 'force': [f_bar] + [0.0] * (dim - 1)},
                                 {'until': 8.0, 'force': [0.0] * dim}]},
        'control': {'period': 0.02, 'design': 'auto'},
        'sim': {'duration': 8.0, 'timestep': 0.0005},
    }


heuristic_picks = st.fixed_dictionaries({
    'rho': st.floats(1e-3, 1.0), 'sigma': st.floats(1e-2, 5.0), 'eta': st.floats(1e-2, 5.0),
    'gamma': st.floats(1e-2, 5.0), 'zeta': st.floats(1e-2, 5.0), 'Gamma': st.floats(1.0, 1e4),
    'B': st.floats(0.1, 500.0), 'q_fraction': st.floats(0.05, 0.95),
})

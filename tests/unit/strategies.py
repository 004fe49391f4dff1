"""Hypothesis strategies: random trees, positions satisfying Assumption 1, masses."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st
import numpy as np
from swarm_teleop_core.generate import random_tree_scenario


@st.composite
def tree_scenarios(draw: Any, min_n: int = 2, max_n: int = 10, dims: tuple[int, ...] = (2, 3)
                   ) -> dict[str, Any]:
    """A scenario mapping with a random spanning tree whose links are < r - epsilon."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 31 - 1)))
    return random_tree_scenario(
        rng, n_slaves=draw(st.integers(min_n, max_n)), dim=draw(st.sampled_from(dims)),
        radius=draw(st.floats(0.5, 3.0)), epsilon_fraction=draw(st.floats(0.1, 0.4)),
        f_bar=draw(st.floats(0.5, 10.0)), push_time=4.0, duration=8.0)


heuristic_picks = st.fixed_dictionaries({
    'rho': st.floats(1e-3, 1.0), 'sigma': st.floats(1e-2, 5.0), 'eta': st.floats(1e-2, 5.0),
    'gamma': st.floats(1e-2, 5.0), 'zeta': st.floats(1e-2, 5.0), 'Gamma': st.floats(1.0, 1e4),
    'B': st.floats(0.1, 500.0), 'q_fraction': st.floats(0.05, 0.95),
})

"""Checks on one robot's 2- or 3-component vectors, on the per-message hot path.

numpy's cost per call (about 1-3 us) is most of the time for arrays this small, so these work
on the Python floats instead; whole-swarm arrays keep using numpy.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def finite(*vectors: np.ndarray | Sequence[float]) -> bool:
    """Whether every component of every vector is finite (no NaN, no inf)."""
    return all(math.isfinite(c) for v in vectors for c in _floats(v))


def norm(v: np.ndarray | Sequence[float]) -> float:
    """Euclidean norm of one vector."""
    return math.hypot(*_floats(v))


def distance(a: np.ndarray | Sequence[float], b: np.ndarray | Sequence[float]) -> float:
    """Euclidean distance between two points of the same dimension."""
    return math.dist(_floats(a), _floats(b))


def _floats(v: np.ndarray | Sequence[float]) -> Sequence[float]:
    return v.tolist() if isinstance(v, np.ndarray) else v

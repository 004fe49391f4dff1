"""Robot models: the facts of properties P.1-P.3 that the design needs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np


class RobotModel(Protocol):
    """An Euler-Lagrange slave (1): the design only needs its bounds."""

    @property
    def inertia_bounds(self) -> tuple[float, float]:
        """(lambda_i1, lambda_i2) with lambda_i1 I <= M_i(x) <= lambda_i2 I (P.1)."""

    @property
    def coriolis_bound(self) -> float:
        """c_i with ||C_i(x, y) z|| <= c_i ||y|| ||z|| (P.3)."""


@dataclass(frozen=True)
class PointMass:
    """M_i = m_i I, C_i = 0: lambda_i1 = lambda_i2 = m_i, c_i = 0."""

    mass: float

    @property
    def inertia_bounds(self) -> tuple[float, float]:
        return (self.mass, self.mass)

    @property
    def coriolis_bound(self) -> float:
        return 0.0


def model_bounds(models: Sequence[RobotModel]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arrays (lambda_1, lambda_2, c) over the slaves."""
    lam1 = np.array([m.inertia_bounds[0] for m in models], dtype=float)
    lam2 = np.array([m.inertia_bounds[1] for m in models], dtype=float)
    c = np.array([m.coriolis_bound for m in models], dtype=float)
    return lam1, lam2, c


def point_masses(masses: Sequence[float]) -> list[PointMass]:
    """The scenario's slaves as point masses."""
    return [PointMass(float(m)) for m in masses]

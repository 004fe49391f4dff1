"""Slave models by name: a scenario slave's ``model:`` (default ``point_mass``).

Adding a model is one new module here (a class with the ``base.SlaveModel`` interface, its
scenario ``KEYS`` and a ``parse`` function) and one line in ``MODELS``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import planar_arm, point_mass, unicycle
from .base import coriolis_force, coriolis_matrix, forward_acceleration, SlaveModel
from .planar_arm import PlanarArm
from .point_mass import PointMass
from .unicycle import Unicycle

__all__ = ['MODELS', 'ModelSpec', 'PlanarArm', 'PointMass', 'SlaveModel', 'Unicycle',
           'all_point_masses', 'coordinate_unit',
           'coriolis_force', 'coriolis_matrix', 'forward_acceleration', 'model_bounds']


@dataclass(frozen=True)
class ModelSpec:
    """A registered model: its scenario keys (name -> required) and its parser."""

    keys: Mapping[str, bool]
    parse: Callable[[dict[str, Any], int, Any], Any]


MODELS: dict[str, ModelSpec] = {
    'point_mass': ModelSpec(point_mass.KEYS, point_mass.parse),
    'planar_arm': ModelSpec(planar_arm.KEYS, planar_arm.parse),
    'unicycle': ModelSpec(unicycle.KEYS, unicycle.parse),
}
DEFAULT_MODEL = 'point_mass'


def all_point_masses(models: Sequence[Any]) -> bool:
    """True when every slave is a point mass (today's exact ZOH paths apply): each model
    says so itself (``is_point_mass``)."""
    return all(m.is_point_mass for m in models)


def coordinate_unit(models: Sequence[Any]) -> str:
    """The unit of the swarm's coordinates (and of r, link lengths, margins): each model's
    ``unit`` ('m' for a model that does not say); 'm' for none; mixed units joined
    ('m|rad')."""
    units = list(dict.fromkeys(getattr(m, 'unit', 'm') for m in models)) or ['m']
    return '|'.join(units)


def model_bounds(models: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arrays (lambda_1, lambda_2, c) over the slaves (P.1, P.3)."""
    lam1 = np.array([m.inertia_bounds[0] for m in models], dtype=float)
    lam2 = np.array([m.inertia_bounds[1] for m in models], dtype=float)
    c = np.array([m.coriolis_bound for m in models], dtype=float)
    return lam1, lam2, c

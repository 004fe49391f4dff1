"""Robot models: the facts of properties P.1-P.3 that the design needs (see ``models/``)."""

from __future__ import annotations

from typing import Sequence

from .models import model_bounds, PointMass, SlaveModel

RobotModel = SlaveModel

__all__ = ['PointMass', 'RobotModel', 'model_bounds', 'point_masses']


def point_masses(masses: Sequence[float]) -> list[PointMass]:
    """The scenario's slaves as point masses."""
    return [PointMass(float(m)) for m in masses]

"""Unicycle (differential-drive) slaves controlled at their look-ahead point.

A unicycle with body centre p, heading th, forward speed v and turn rate w moves as
p' = v e(th), th' = w, with e(th) = (cos th, sin th) and n(th) = (-sin th, cos th). Its
look-ahead point h = p + d e(th) (d > 0 the look-ahead distance) has

    h'  = v e + d w n,
    h'' = (v' - d w^2) e + (v w + d w') n.

The law (13) acts on a point mass m h'' = u. The *dynamic extension* picks the accelerations
that make this exact: with a = u / m,

    v' = a . e + d w^2,       w' = (a . n - v w) / d,

which exist for every heading and speed since d > 0 (``extension_accelerations``). Integrated
to (v, w) and sent to the robot, the look-ahead points are the paper's point masses
(M = m I, C = 0: P.1-P.3 with lambda_1 = lambda_2 = m, c = 0), so the model is a
``PointMass`` at h for the law, the design and the simulator. Bodies stay within r because
|p_i - p_j| <= |h_i - h_j| + d_i + d_j: the scenario is designed with the radius r - 2 d_max
(``radius_allowance``), and its initial look-ahead links must be within r - 2 d_max - epsilon.

Limits: |v| <= v_max, |w| <= w_max. A clipped command no longer realises m h'' = u, which
voids the guarantee; ``integrate_extension`` reports it.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from .point_mass import PointMass

# scenario keys (required?) besides position and model; a unicycle starts at rest
KEYS = {'mass': True, 'lookahead': True, 'heading': False, 'v_max': True, 'w_max': True}


@dataclass(frozen=True)
class Unicycle(PointMass):
    """A differential-drive robot whose look-ahead point is the law's point mass m."""

    lookahead: float = 0.05  # d [m]
    heading: float = 0.0  # initial heading [rad]
    v_max: float = 0.22  # [m/s]
    w_max: float = 2.84  # [rad/s]
    dof: int = 2
    name: str = 'unicycle'

    @property
    def radius_allowance(self) -> float:
        """2d: the design uses r - 2d so that body centres stay within r."""
        return 2.0 * self.lookahead

    def law_position(self, position: np.ndarray) -> np.ndarray:
        """The law's state from the scenario's body centre: h = p + d e(heading)."""
        return lookahead_point(np.asarray(position, dtype=float), self.heading,
                               self.lookahead)

    @property
    def speed_limit(self) -> float:
        """min(v_max, d w_max): any look-ahead velocity up to this speed is within both
        limits at every heading (v = h'.e and d w = h'.n are each at most |h'|)."""
        return min(self.v_max, self.lookahead * self.w_max)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), 'model': self.name, 'lookahead': self.lookahead,
                'heading': self.heading, 'v_max': self.v_max, 'w_max': self.w_max,
                'radius_allowance': self.radius_allowance,
                'bounds': 'exact at the look-ahead point (dynamic extension: m h\'\' = u)'}


def heading_vectors(heading: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(e, n): the unit vectors along and to the left of the heading, shape (..., 2)."""
    th = np.asarray(heading, dtype=float)
    c, s = np.cos(th), np.sin(th)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def lookahead_point(centre: np.ndarray, heading: np.ndarray | float,
                    lookahead: np.ndarray | float) -> np.ndarray:
    """h = p + d e(th), vectorised over leading axes."""
    e, _ = heading_vectors(heading)
    return np.asarray(centre, dtype=float) + np.asarray(lookahead, dtype=float)[..., None] * e


def centre_point(point: np.ndarray, heading: np.ndarray | float,
                 lookahead: float) -> np.ndarray:
    """p = h - d e(th): the body centre of a look-ahead point."""
    e, _ = heading_vectors(heading)
    return np.asarray(point, dtype=float) - float(lookahead) * e


def lookahead_velocity(heading: np.ndarray | float, v: np.ndarray | float,
                       w: np.ndarray | float, lookahead: float) -> np.ndarray:
    """h' = v e + d w n."""
    e, n = heading_vectors(heading)
    return np.asarray(v, dtype=float)[..., None] * e + \
        (float(lookahead) * np.asarray(w, dtype=float))[..., None] * n


def extension_accelerations(force: np.ndarray, mass: float, heading: np.ndarray | float,
                            v: np.ndarray | float, w: np.ndarray | float,
                            lookahead: float) -> tuple[np.ndarray, np.ndarray]:
    """(v', w') with m h'' = u exactly: v' = a.e + d w^2, w' = (a.n - v w) / d, a = u / m
    (module docstring; the plant (1) with M = m I at the look-ahead point)."""
    a = np.asarray(force, dtype=float) / float(mass)
    e, n = heading_vectors(heading)
    v, w = np.asarray(v, dtype=float), np.asarray(w, dtype=float)
    d = float(lookahead)
    return np.sum(a * e, axis=-1) + d * w * w, (np.sum(a * n, axis=-1) - v * w) / d


@dataclass(frozen=True)
class ExtensionStep:
    """One period of the dynamic extension: the (v, w) to send and whether a limit cut it."""

    v: float
    w: float
    saturated_v: bool
    saturated_w: bool

    @property
    def saturated(self) -> bool:
        return self.saturated_v or self.saturated_w


def integrate_extension(force: np.ndarray, model: Unicycle, heading: float, v: float,
                        w: float, dt: float) -> ExtensionStep:
    """(v, w) after ``dt`` of the extension's accelerations held (explicit Euler, the
    command's rate), clipped to |v| <= v_max, |w| <= w_max; a clip is reported."""
    dv, dw = extension_accelerations(force, model.mass, heading, v, w, model.lookahead)
    v_new = float(v + float(dv) * dt)
    w_new = float(w + float(dw) * dt)
    if not (math.isfinite(v_new) and math.isfinite(w_new)):
        return ExtensionStep(0.0, 0.0, True, True)
    v_out = min(max(v_new, -model.v_max), model.v_max)
    w_out = min(max(w_new, -model.w_max), model.w_max)
    return ExtensionStep(v_out, w_out, v_out != v_new, w_out != w_new)


def parse(entry: dict[str, Any], dim: int, check: Any) -> Unicycle | None:
    """A unicycle from its scenario entry (None if a problem was recorded)."""
    ok = True
    if dim != 2:
        check.add('model', f'a unicycle moves in the plane: needs dim 2, got {dim}')
        ok = False
    if 'velocity' in entry:
        check.add('velocity', 'a unicycle starts at rest (its speed is the dynamic '
                  "extension's state); remove the key")
        ok = False
    mass = check.positive('mass', entry['mass'])
    d = check.positive('lookahead', entry['lookahead'])
    v_max = check.positive('v_max', entry['v_max'])
    w_max = check.positive('w_max', entry['w_max'])
    heading = entry.get('heading', 0.0)
    if isinstance(heading, bool) or not isinstance(heading, (int, float)) or \
            not math.isfinite(heading):
        check.add('heading', f'must be a finite number [rad], got {heading!r}')
        ok = False
    if not ok or None in (mass, d, v_max, w_max):
        return None
    return Unicycle(mass=float(mass), lookahead=float(d), heading=float(heading),
                    v_max=float(v_max), w_max=float(w_max))

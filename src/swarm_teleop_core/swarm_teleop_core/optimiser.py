"""Continuous search of Theorem 1's free parameters for following (used by ``autodesign``).

The objective is the steady follow speed of ``following.steady_push_state`` (the travelling
state under a constant f_bar push on slave 1), maximised over the log-parameters
z = (log10 rho, log10 sigma, log10 eta, log10 gamma, log10 zeta, log10 Gamma, log10 B,
q fraction) subject to

- Theorem 1 (steps 2-5 feasible: (22) Dbar_i >= 0, (4), (23), V_p(0) + Delta < psi_max);
- the sampled-loop predictor, with the design's relay and compute delays: the spectral radius
  of the zero-order-hold loop linearised at x(0) below ``Limits.start`` (stable where the run
  starts), and linearised at the travelling state of ``following.steady_push_state`` below
  ``Limits.settle`` (where the swarm is when the operator lets go: its slowest mode must settle
  in time). x(0) is no
  equilibrium (the barrier pulls the links in), the travelling state is one, in the frame
  moving with the swarm.

Nelder-Mead (scipy.optimize.minimize) on -log(speed) plus an exterior penalty on the radius
excess, from the best quasi-random samples; every evaluated point that meets the constraints
strictly is recorded, and the best of them is returned, so the penalty's softness never
admits a design that breaks a constraint. Deterministic: no random numbers once the starts are
given.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time
from typing import Sequence

import numpy as np
from scipy.optimize import minimize

from .analysis import law_spectral_radius
from .design import Design, HeuristicParameters, theorem1_design
from .el_plant import plant_for
from .following import push_direction_of, steady_push_state, SteadyPush
from .robot import RobotModel
from .scenario import Scenario

NAMES = ('rho', 'sigma', 'eta', 'gamma', 'zeta', 'Gamma', 'B')
PENALTY = 200.0
INFEASIBLE = 1e6


@dataclass(frozen=True)
class Limits:
    """Spectral-radius limits of the predictor: ``start`` at x(0),
    ``settle`` at the travelling state, where the swarm is when the operator lets go."""

    start: float
    settle: float


@dataclass
class Evaluated:
    """One candidate: its pick, design, steady follow speed and predictor radii."""

    pick: dict[str, float]
    design: Design
    speed: float
    radius: float  # at x(0)
    settle_radius: float = math.inf  # at the travelling state
    steady: SteadyPush | None = None

    def excess(self, limits: Limits) -> float:
        """How far the predictor is over its limits (<= 0 when met), relative to 1 - limit."""
        return max((self.radius - limits.start) / max(1.0 - limits.start, 1e-6),
                   (self.settle_radius - limits.settle) / max(1.0 - limits.settle, 1e-6))

    def meets(self, limits: Limits) -> bool:
        """Theorem 1 feasible, the predictor below its limits and a finite speed."""
        return self.design.feasible and math.isfinite(self.speed) and self.excess(limits) < 0


def pick_to_vector(pick: dict[str, float]) -> np.ndarray:
    """z of the module docstring from a pick."""
    return np.array([math.log10(pick[name]) for name in NAMES] + [pick['q_fraction']])


def vector_to_pick(z: np.ndarray, box: dict[str, tuple[float, float]],
                   q_range: tuple[float, float]) -> dict[str, float]:
    """The pick of z, clipped to the search box."""
    pick = {name: 10.0 ** float(np.clip(z[k], *box[name])) for k, name in enumerate(NAMES)}
    pick['q_fraction'] = float(np.clip(z[-1], *q_range))
    return pick


class OutOfTime(Exception):
    """The search's budget ran out during an evaluation."""


class Evaluator:
    """Evaluates picks for one scenario, period and delay pair (memoised by pick)."""

    def __init__(self, scenario: Scenario, period: float, relay_delay: int,
                 compute_delay: float, models: Sequence[RobotModel] | None = None,
                 gain_form: str = 'corrected') -> None:
        self.scenario, self.period = scenario, period
        self.relay_delay, self.compute_delay = relay_delay, compute_delay
        self.models, self.gain_form = models, gain_form
        self.push = scenario.f_bar * push_direction_of(scenario)
        self.configurations = [scenario.positions]
        self.evaluated: list[Evaluated] = []
        self._memo: dict[tuple, Evaluated] = {}
        self._recorded: set[tuple] = set()
        self.deadline: float | None = None  # time.monotonic() after which __call__ stops

    def design(self, pick: dict[str, float]) -> Design:
        """Theorem 1 steps 2-5 for a pick."""
        params = HeuristicParameters.from_mapping(pick, self.scenario.n_slaves)
        return theorem1_design(self.scenario, params, self.models, method='auto',
                               gain_form=self.gain_form)

    def radii(self, design: Design, steady: SteadyPush | None) -> tuple[float, float]:
        """The predictor: (spectral radius at x(0) at rest, spectral radius at the travelling
        state under the push)."""
        return self.radii_at(design, steady, self.relay_delay)

    def radii_at(self, design: Design, steady: SteadyPush | None, relay_delay: int
                 ) -> tuple[float, float]:
        """``radii`` with neighbour relays ``relay_delay`` periods late."""
        s = self.scenario
        # point masses: the exact ZOH of the masses; other models: their sampled plant,
        # linearised at x(0) (el_plant.plant_for)
        plant = plant_for(s, design, self.period)

        def radius(x: np.ndarray, v: np.ndarray) -> float:
            return law_spectral_radius(x, v, s.tree, design.gains(), plant, self.period,
                                       relay_delay, self.compute_delay)
        start = 0.0
        for x in self.configurations:
            start = max(start, radius(x, s.velocities))
            if start >= 1.0:
                return start, math.inf
        if steady is None or not steady.converged:
            return start, math.inf
        return start, radius(steady.positions,
                             np.broadcast_to(steady.velocity, s.positions.shape))

    @staticmethod
    def key(pick: dict[str, float]) -> tuple:
        """The memo key of a pick."""
        return tuple(round(pick[k], 12) for k in (*NAMES, 'q_fraction'))

    def adopt(self, items: Sequence[Evaluated], record: bool) -> None:
        """Take candidates evaluated elsewhere (another process) into the memo; with
        ``record`` (candidates evaluated with their radii) they go into ``evaluated`` too, in
        order, each once."""
        for item in items:
            key = self.key(item.pick)
            known = self._memo.get(key)
            if known is None or (record and not math.isfinite(known.radius)
                                 and key not in self._recorded):
                self._memo[key] = item
                known = item
            if record and key not in self._recorded:
                self._recorded.add(key)
                self.evaluated.append(known)

    def __call__(self, pick: dict[str, float], with_radius: bool = True) -> Evaluated:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise OutOfTime()
        key = self.key(pick)
        if key in self._memo and (not with_radius or math.isfinite(self._memo[key].radius)):
            return self._memo[key]
        if key in self._memo:
            item = self._memo[key]
            design, steady = item.design, item.steady
        else:
            design = self.design(pick)
            steady = steady_push_state(design, self.scenario.tree, self.push) \
                if design.feasible else None
        speed = steady.speed if steady is not None and steady.converged else math.nan
        start, settle = self.radii(design, steady) if with_radius and design.feasible \
            else (math.inf, math.inf)
        item = Evaluated(dict(pick), design, speed, start, settle, steady)
        self._memo[key] = item
        if with_radius and key not in self._recorded:
            self._recorded.add(key)
            self.evaluated.append(item)
        return item


def objective(item: Evaluated, limits: Limits) -> float:
    """-log(speed) plus the penalty on the predictor's excess (INFEASIBLE off Theorem 1)."""
    if not item.design.feasible or not math.isfinite(item.speed) or item.speed <= 0.0:
        return INFEASIBLE
    excess = max(0.0, item.excess(limits))
    return -math.log(item.speed) + PENALTY * min(excess, 1e3)


def optimise(evaluator: Evaluator, starts: Sequence[dict[str, float]], limits: Limits,
             box: dict[str, tuple[float, float]], q_range: tuple[float, float],
             max_evaluations: int = 150, deadline: float | None = None) -> list[Evaluated]:
    """Nelder-Mead from each start; every evaluated candidate meeting the constraints, best
    (fastest) first. Stops where it is at ``deadline`` (``time.monotonic``)."""
    evaluator.deadline = deadline
    for start in starts:
        z0 = pick_to_vector(start)

        def f(z: np.ndarray) -> float:
            return objective(evaluator(vector_to_pick(z, box, q_range)), limits)
        simplex = [z0] + [z0 + np.eye(len(z0))[k] * (0.3 if k < len(NAMES) else 0.1)
                          for k in range(len(z0))]
        try:
            minimize(f, z0, method='Nelder-Mead',
                     options={'maxfev': max_evaluations, 'xatol': 1e-3, 'fatol': 1e-4,
                              'initial_simplex': np.array(simplex)})
        except OutOfTime:
            break
    evaluator.deadline = None
    good = [item for item in evaluator.evaluated if item.meets(limits)]
    good.sort(key=lambda item: -item.speed)
    return good

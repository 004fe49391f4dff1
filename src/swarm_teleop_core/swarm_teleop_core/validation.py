"""Validation of a design for late data: several operator profiles, at the design delay and
beyond (README, "Designing for late relays").

Delay is outside Theorem 1, so a design for relays D periods late is accepted only if sampled
nonlinear runs keep every link under every profile of ``validation_profiles``, each at relay
delays D, D + 2 and 2 D (``validation_delays``):

- sustained f_bar pushes on slave 1 along the scenario's push, against it and across it;
- square waves of f_bar along the push, half-periods ``SQUARE_HALF_PERIODS``;
- two operators that react to the swarm (Assumption 2 still holds, |f| = f_bar): one pulls
  slave 1 away from the neighbour it is furthest from, along that link; one pushes along
  s_1 = xdot_1 + sigma theta_1 (6), the direction that feeds V of (14) fastest
  (s_1^T f / b_1 in (15), the worst force of the certificate).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .controllers import swarm_controller
from .design import Design
from .following import FOLLOW_PUSH_TIME, push_direction_of
from .law import swarm_theta
from .metrics import link_report
from .scenario import Scenario
from .simulate import ForceFeedback, simulate
from .world.pacer import admitted_late_steps, LATE_FRACTION as PACER_LATE_FRACTION, \
    longest_admitted_run, WINDOW as PACER_WINDOW

SQUARE_HALF_PERIODS = (0.25, 1.0, 3.0)


@dataclass(frozen=True)
class Profile:
    """One validation profile: a name and the operator as (t, x, v) -> f."""

    name: str
    force: ForceFeedback


def _constant(force: np.ndarray) -> ForceFeedback:
    return lambda t, x, v: force


def _square(force: np.ndarray, half_period: float) -> ForceFeedback:
    return lambda t, x, v: force if int(t // half_period) % 2 == 0 else -force


def _pull_along_longest_link(scenario: Scenario) -> ForceFeedback:
    neighbours = np.asarray(scenario.tree.neighbours[0], dtype=int)

    def force(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        links = x[0] - x[neighbours]
        lengths = np.linalg.norm(links, axis=1)
        k = int(np.argmax(lengths))
        return scenario.f_bar * links[k] / lengths[k] if lengths[k] > 0 else np.zeros_like(x[0])
    return force


def _along_s1(scenario: Scenario, design: Design) -> ForceFeedback:
    push = scenario.f_bar * push_direction_of(scenario)

    def force(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        theta_1 = swarm_theta(x, scenario.tree, design.P, design.Q, design.r)[0]
        s_1 = v[0] + design.sigma * theta_1
        norm = float(np.linalg.norm(s_1))
        return scenario.f_bar * s_1 / norm if norm > 1e-12 else push
    return force


def validation_profiles(scenario: Scenario, design: Design) -> list[Profile]:
    """The operator profiles of the module docstring."""
    p = push_direction_of(scenario)
    across = np.zeros_like(p)
    across[int(np.argmin(np.abs(p)))] = 1.0
    across -= (across @ p) * p
    across /= np.linalg.norm(across)
    f = scenario.f_bar
    profiles = [Profile('push along f', _constant(f * p)),
                Profile('push against f', _constant(-f * p)),
                Profile('push across f', _constant(f * across)),
                Profile('push across f, other side', _constant(-f * across))]
    profiles += [Profile(f'square wave along f, half-period {half:g} s', _square(f * p, half))
                 for half in SQUARE_HALF_PERIODS]
    profiles += [Profile('pull slave 1 along its longest link',
                         _pull_along_longest_link(scenario)),
                 Profile('push along s_1', _along_s1(scenario, design))]
    return profiles


def _run_cases(scenario: Scenario, design: Design, period: float, duration: float,
               margin: float, cases: list[tuple[dict[str, Any], dict[str, Any]]]
               ) -> tuple[list[dict[str, Any]], bool]:
    """Sampled runs of ``cases`` (what to report, ``simulate`` keywords) in order until one
    loses a link or comes within ``margin`` r of losing it: (the runs' reports, all kept)."""
    controller = swarm_controller('tree_connectivity', design, scenario.tree,
                                  scenario.positions)
    runs: list[dict[str, Any]] = []
    for label, keywords in cases:
        run = simulate(scenario, controller, period=period, duration=duration,
                       stop_distance=scenario.radius, **keywords)
        report = link_report(run.x, scenario.tree, scenario.radius)
        complete = (not run.diverged) and run.t[-1] >= duration - 0.5 * period
        kept = complete and report['connectivity_preserved'] and \
            report['min_margin'] > margin * scenario.radius
        runs.append({**label, 'links_kept': bool(kept),
                     'max_link_distance': report['max_link_distance']})
        if not kept:
            return runs, False
    return runs, True


def validation_delays(relay_delay: int) -> list[int]:
    """D, D + 2 and 2 D (just 0 for a design without relay delay)."""
    if relay_delay <= 0:
        return [0]
    return sorted({relay_delay, relay_delay + 2, 2 * relay_delay})


def validate_profiles(scenario: Scenario, design: Design, period: float, relay_delay: int,
                      compute_delay: float = 0, margin: float = 0.0,
                      duration: float = FOLLOW_PUSH_TIME) -> dict[str, Any]:
    """Every profile at every delay of ``validation_delays``; ``links_kept`` when every run
    kept every link with margin ``margin`` r. Stops at the first failure."""
    cases = [({'profile': profile.name, 'relay_delay_steps': delay},
              {'relay_delay': delay, 'compute_delay': compute_delay, 'feedback': profile.force})
             for delay in validation_delays(relay_delay)
             for profile in validation_profiles(scenario, design)]
    runs, kept_all = _run_cases(scenario, design, period, duration, margin, cases)
    worst = max(runs, key=lambda item: item['max_link_distance'])
    return {'links_kept': kept_all, 'runs': len(runs), 'delays': validation_delays(relay_delay),
            'profiles': [p.name for p in validation_profiles(scenario, design)],
            'worst': worst, 'failed': None if kept_all else runs[-1]}


@dataclass(frozen=True)
class Lateness:
    """Intermittent lateness a realtime design must cover (docs/design.md, "Realtime").

    The realtime world applies each slave's newest force at the tick that ends a step
    (``world.pacer``): a force that missed its tick is one period late, and the world holds
    the slave's previous force instead. The pacer slows the world when more than its
    ``late_fraction`` of a window's steps had a late force, or one later than the design
    covers. A design covers ``fraction`` of the steps late (each slave on its own, and every
    slave at once), ``burst`` seconds of every force late in a row, and what the pacer admits
    without acting (``window``, ``late_fraction``: ``admitted_late_steps`` of every window,
    every slave, back to back, and ``longest_admitted_run`` steps in a row: the burst is at
    least that long)."""

    fraction: float = 0.2
    burst: float = 1.0
    seed: int = 0
    window: int = PACER_WINDOW
    late_fraction: float = PACER_LATE_FRACTION

    def burst_steps(self, period: float) -> int:
        """Steps of the burst: ``burst`` seconds, and no fewer than the pacer lets through."""
        return max(1, int(round(self.burst / period)),
                   longest_admitted_run(self.window, self.late_fraction))

    def masks(self, steps: int, n_slaves: int, period: float) -> dict[str, np.ndarray]:
        """The lateness patterns validated (bool, steps + 1 by N: force late), by name."""
        rng = np.random.default_rng(self.seed)
        each = rng.random((steps + 1, n_slaves)) < self.fraction
        together = np.repeat((rng.random(steps + 1) < self.fraction)[:, None], n_slaves, 1)
        burst = np.zeros((steps + 1, n_slaves), dtype=bool)
        start = (steps + 1) // 2
        length = self.burst_steps(period)
        burst[start:start + length] = True
        admitted = admitted_late_steps(self.window, self.late_fraction)
        pacer = np.zeros((steps + 1, n_slaves), dtype=bool)
        pacer[(np.arange(steps + 1) % self.window) < admitted] = True
        return {f'{self.fraction:.0%} of the forces late, each slave on its own': each,
                f'{self.fraction:.0%} of the steps with every force late': together,
                f'every force late for {length * period:g} s': burst,
                f'every force late {admitted} steps of every {self.window} (what the pacer '
                'admits)': pacer}


def validate_lateness(scenario: Scenario, design: Design, period: float, relay_delay: int,
                      lateness: Lateness, margin: float = 0.0,
                      duration: float = FOLLOW_PUSH_TIME,
                      compute_delay: float = 0) -> dict[str, Any]:
    """Every profile of ``validation_profiles`` under every pattern of ``Lateness.masks``, at
    the design's relay delay and ``compute_delay`` (periods, may be fractional); ``links_kept``
    when every run kept every link with margin ``margin`` r. Stops at the first failure."""
    steps = int(round(duration / period))
    masks = lateness.masks(steps, scenario.n_slaves, period)
    cases = [({'profile': profile.name, 'lateness': pattern},
              {'relay_delay': relay_delay, 'compute_delay': compute_delay,
               'feedback': profile.force, 'late': mask})
             for pattern, mask in masks.items()
             for profile in validation_profiles(scenario, design)]
    runs, kept_all = _run_cases(scenario, design, period, duration, margin, cases)
    worst = max(runs, key=lambda item: item['max_link_distance'])
    return {'links_kept': kept_all, 'runs': len(runs), 'patterns': list(masks),
            'fraction': lateness.fraction, 'burst': lateness.burst, 'worst': worst,
            'failed': None if kept_all else runs[-1]}


# pose -> force latency, p99, of the realtime system at N = 24 (bench/results/runtime.md,
# "Realtime", 18.6 ms; 8-10 ms at N = 6, bench/results/latency.md): what realtime designs
# assume when the run's own swarm has not been measured yet (experiment: the latency cache)
MEASURED_LATENCY_P99 = 0.0186
# a measured p99 is covered with this factor and this many seconds on top (a later run of
# the same swarm on the same host varies by some ms: docs/design.md, "Realtime")
LATENCY_MARGIN_FACTOR = 1.25
LATENCY_MARGIN_S = 0.002


def covered_latency(measured_p99: float) -> float:
    """The pose -> force latency a design covers for a measured p99 [s]: with the margin."""
    if not measured_p99 >= 0:
        raise ValueError(f'latency_p99: must be non-negative, got {measured_p99!r}')
    return LATENCY_MARGIN_FACTOR * measured_p99 + LATENCY_MARGIN_S


def realtime_timing(period: float, latency_p99: float = MEASURED_LATENCY_P99
                    ) -> tuple[int, Lateness]:
    """The compute delay a realtime design of the simulated world assumes and the lateness
    it must cover.

    The world applies a slave's force for step k at the tick that ends step k when it came
    within the period, else it holds the previous one (a period late). A late force counts
    for the pacer (``world.pacer``): more than ``admitted_late_steps`` of a window, or a
    force later than the design covers, and it slows the world until the forces come in
    time. So in the simulator the latency never becomes a sustained delay: the compute delay
    is 0, and what the pacer lets through is covered as intermittent lateness
    (``Lateness``). A p99 above the period costs real time instead
    (``expected_real_time_factor``). Plants that do not wait: ``input_delay_periods``."""
    if not period > 0:
        raise ValueError(f'period: must be positive, got {period!r}')
    if not latency_p99 >= 0:
        raise ValueError(f'latency_p99: must be non-negative, got {latency_p99!r}')
    return 0, Lateness()


def expected_real_time_factor(period: float, latency: float) -> float:
    """The real-time factor the pacer will settle near when forces take ``latency`` [s]:
    1 while it is under the period h, about h / latency beyond (each step then lasts the
    latency in wall time)."""
    if not (period > 0 and latency >= 0):
        raise ValueError(f'period and latency: must be positive, got {period!r}, {latency!r}')
    return 1.0 if latency <= period else period / latency


def input_delay_periods(period: float, *delays: float) -> float:
    """The input delay of a plant that does not wait (robots, the emulator), in periods and
    not rounded: the sum of the path's ``delays`` [s] (motion capture, pose -> force, the
    command's sending and transport, the robot's response) over h. ``simulate`` and
    ``analysis.delayed_closed_loop`` apply a fractional delay c + a as u_{k-c-1} for the first
    a h of a step and u_{k-c} for the rest."""
    if not period > 0:
        raise ValueError(f'period: must be positive, got {period!r}')
    for value in delays:
        if not (value >= 0 and np.isfinite(value)):
            raise ValueError(f'input delay: every part must be a non-negative number of '
                             f'seconds, got {value!r}')
    return float(sum(delays)) / period

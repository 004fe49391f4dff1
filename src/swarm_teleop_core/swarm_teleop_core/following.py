"""The following figure: how fast, and how far, the certified swarm goes where it is pushed.

The paper's aim is that the operator's command "should not be entirely rejected" while every
link is kept. Two figures say how much of it gets through (README, "Following"):

- **follow speed** [m/s]: the operator pushes slave 1 with a constant force of magnitude f_bar
  (the largest Assumption 2 allows) for ``FOLLOW_PUSH_TIME`` = 8 s, from x(0) at rest, in the
  sampled loop the design runs in (its period, relay and compute delays, zero-order hold); the
  follow speed is the centroid's mean speed along the force over the last half of the push.
  A run that loses a link or diverges has no follow speed (NaN).
- **displacement along f** [m]: the centroid's displacement projected on the operator's mean
  force direction over a run (``metrics.displacement_along``).

``steady_push_state`` gives the travelling state the first figure tends to, without a
simulation (the optimiser of ``autodesign`` uses it): under a constant push f on slave 1 of
the law (13), u_i = -(K_i + D_i) xdot_i - (sigma K_i + B_i) theta_i (Remark 1), every slave
moves at a common velocity v with every M_i xddot_i = 0, so

    (K_i + D_i) v + c_i theta_i = f delta_i1,   c_i = sigma K_i + B_i.

On a tree theta_i = sum_j grad psi(x_ij) (7), (8) sums to zero, hence
    v = (f / c_1) / sum_i (K_i + D_i) / c_i,
and theta fixes every link's force w_e = a_e x_e (a tree carries its node loads along unique
paths), from which |x_e| follows by inverting the monotone a(|x|) |x| of (8). K_i depends on
the stretched links (19), (22), so the state is found by a fixed-point iteration.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np

from .controllers import swarm_controller, SwarmController
from .design import Design
from .graph import Tree
from .law import swarm_coupling_gain
from .scenario import Scenario
from .simulate import Run, simulate, simulate_many, Trajectory

FOLLOW_PUSH_TIME = 8.0


@dataclass(frozen=True)
class SteadyPush:
    """The travelling state under a constant push on slave 1 (no delay)."""

    speed: float  # |v| [m/s], v parallel to f
    positions: np.ndarray  # (N, n), slave 1 at the origin
    velocity: np.ndarray  # (n,)
    K: np.ndarray  # K_i at that state
    max_link: float  # longest link [m]
    converged: bool


def push_direction_of(scenario: Scenario) -> np.ndarray:
    """Unit direction of the scenario's first non-zero push (the first axis when none)."""
    for segment in scenario.profile:
        norm = float(np.linalg.norm(segment.force))
        if norm > 0.0:
            return np.asarray(segment.force, dtype=float) / norm
    unit = np.zeros(scenario.dim)
    unit[0] = 1.0
    return unit


_LOAD_TO_LINKS: dict[tuple, np.ndarray] = {}


def _load_to_links(tree: Tree) -> np.ndarray:
    """Pseudo-inverse of the incidence matrix (theta = E w, w the link forces), cached."""
    key = (tree.n_nodes, tuple(map(tuple, tree.edge_array.tolist())))
    if key not in _LOAD_TO_LINKS:
        e = tree.edge_array
        inc = np.zeros((tree.n_nodes, len(e)))
        inc[e[:, 0], np.arange(len(e))] = 1.0
        inc[e[:, 1], np.arange(len(e))] = -1.0
        _LOAD_TO_LINKS[key] = np.linalg.pinv(inc)
    return _LOAD_TO_LINKS[key]


def link_length_for_force(force: np.ndarray, P: float, Q: float, r: float) -> np.ndarray:
    """|x| with a(|x|) |x| = force, a of (8): the inverse of the barrier's spring law.

    With R = r^2 + Q, g(d) = 2 P R d - force (R - d^2)^2 rises from -force R^2 < 0 at d = 0
    (g' = 2 P R + 4 force d (R - d^2) > 0) to 2 P R^1.5 > 0 at d = sqrt(R): one root,
    found by Newton steps kept inside a shrinking bracket (bisection when a step leaves it)."""
    w = np.asarray(force, dtype=float)
    R = r * r + Q
    root_r = math.sqrt(R)
    # bracket: a(d) d >= 2 P d / R (so d <= w R / 2P) and a(d) d <= 2 P R^1.5 / (R - d^2)^2
    hi = np.minimum(w * R / (2.0 * P), root_r)
    with np.errstate(divide='ignore', over='ignore'):  # a tiny force: far = -inf, lo = 0
        far = R - np.sqrt(2.0 * P * R * root_r / np.where(w > 0, w, np.inf))
    lo = np.minimum(np.sqrt(np.maximum(far, 0.0)), hi)
    d = 0.5 * (lo + hi)
    for _ in range(60):
        gap = R - d * d
        g = 2.0 * P * R * d - w * gap * gap
        lo, hi = np.where(g < 0, d, lo), np.where(g < 0, hi, d)
        step = d - g / (2.0 * P * R + 4.0 * w * d * gap)
        d_new = np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi))
        # relative to d: a tiny force has a tiny root, which an absolute test (1e-12 sqrt R)
        # left 0.2 % off at 1e-9 N (hypothesis found it)
        if np.all(np.abs(d_new - d) <= 1e-13 * np.abs(d_new)):
            return d_new
        d = d_new
    return d


def steady_push_state(design: Design, tree: Tree, force: np.ndarray,
                      iterations: int = 40, tol: float = 1e-6) -> SteadyPush:
    """The travelling state of (1) + (13) under the constant push ``force`` on slave 1
    (module docstring); K_i from (19), (22) at the stretched links."""
    g = design.gains()
    f = np.asarray(force, dtype=float)
    n_nodes, dim = tree.n_nodes, f.shape[0]
    pinv = _load_to_links(tree)
    e = tree.edge_array
    K = np.array(design.K0, dtype=float)
    x = np.zeros((n_nodes, dim))
    load = np.zeros((n_nodes, dim))
    load[0] = f
    speed, v, converged = 0.0, np.zeros(dim), False
    for _ in range(iterations):
        c = g.sigma * K + g.B
        v = (f / c[0]) / float(np.sum((K + g.D) / c))
        theta = (load - (K + g.D)[:, None] * v) / c[:, None]
        w = pinv @ theta  # link forces a_e x_e, x_e = x_head - x_tail
        mag = np.linalg.norm(w, axis=1)
        d = link_length_for_force(mag, g.P, g.Q, g.r)
        links = np.where(mag[:, None] > 0, w / np.where(mag > 0, mag, 1.0)[:, None], 0.0) \
            * d[:, None]
        x = _positions_from_links(tree, links)
        K_new = swarm_coupling_gain(x, tree, g)
        new_speed = float(np.linalg.norm(v))
        change = float(np.max(np.abs(K_new - K) / (np.abs(K_new) + 1e-12)))
        K = K_new
        if abs(new_speed - speed) <= tol * max(new_speed, 1e-12) and change <= tol:
            converged = True
            break
        speed = new_speed
    lengths = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    return SteadyPush(speed=float(np.linalg.norm(v)), positions=x, velocity=v, K=K,
                      max_link=float(lengths.max()) if lengths.size else 0.0,
                      converged=converged)


_LINKS_TO_POSITIONS: dict[tuple, np.ndarray] = {}


def _links_to_positions(tree: Tree) -> np.ndarray:
    """S (N, E) with positions = S links (slave 1 at the origin, x_head - x_tail = links[e]):
    each slave's path from slave 1, signed by the links' orientation; cached per tree."""
    key = (tree.n_nodes, tuple(map(tuple, tree.edge_array.tolist())))
    if key not in _LINKS_TO_POSITIONS:
        e = tree.edge_array
        S = np.zeros((tree.n_nodes, len(e)))
        known = np.zeros(tree.n_nodes, dtype=bool)
        known[0] = True
        remaining = list(range(len(e)))
        while remaining:
            left = []
            for k in remaining:
                a, b = e[k]
                if known[a]:
                    S[b], known[b] = S[a], True
                    S[b, k] -= 1.0
                elif known[b]:
                    S[a], known[a] = S[b], True
                    S[a, k] += 1.0
                else:
                    left.append(k)
            if len(left) == len(remaining):
                raise ValueError('the tree is not connected')
            remaining = left
        _LINKS_TO_POSITIONS[key] = S
    return _LINKS_TO_POSITIONS[key]


def _positions_from_links(tree: Tree, links: np.ndarray) -> np.ndarray:
    """Positions (slave 1 at the origin) with x_head - x_tail = links[e] along the tree."""
    return _links_to_positions(tree) @ links


def follow_speed(scenario: Scenario, design: Design, direction: np.ndarray | None = None,
                 period: float | None = None, relay_delay: int | None = None,
                 compute_delay: float | None = None, push_time: float = FOLLOW_PUSH_TIME,
                 controller_name: str = 'tree_connectivity',
                 controller: SwarmController | None = None) -> dict[str, Any]:
    """The follow speed (module docstring) measured by a sampled run; delays and period
    default to the design's. Returns speed, links_kept, max_link_distance, direction."""
    h, relay, comp = _follow_timing(scenario, design, period, relay_delay, compute_delay)
    unit = _follow_direction(scenario, direction)
    push = scenario.f_bar * unit
    if controller is None:
        controller = swarm_controller(controller_name, design, scenario.tree,
                                      scenario.positions)
    run = simulate(scenario, controller, period=h, duration=push_time,
                   profile=lambda t: push, stop_distance=scenario.radius,
                   relay_delay=relay, compute_delay=comp)
    return _follow_report(scenario, run, unit, push_time, h, relay, comp)


def follow_speeds(scenario: Scenario, designs: Sequence[Design], period: float,
                  relay_delay: int, compute_delay: float,
                  push_time: float = FOLLOW_PUSH_TIME) -> list[dict[str, Any]]:
    """``follow_speed`` of several designs at one period and delay pair, their runs
    integrated as one stacked plant (``simulate.simulate_many``); the same reports."""
    unit = _follow_direction(scenario, None)
    push = scenario.f_bar * unit
    runs = [Run(swarm_controller('tree_connectivity', design, scenario.tree,
                                 scenario.positions), push_time, profile=lambda t: push)
            for design in designs]
    done = simulate_many(scenario, runs, period=period, stop_distance=scenario.radius,
                         relay_delay=relay_delay, compute_delay=compute_delay)
    return [_follow_report(scenario, run, unit, push_time, period, relay_delay, compute_delay)
            for run in done]


def _follow_timing(scenario: Scenario, design: Design, period: float | None,
                   relay_delay: int | None, compute_delay: float | None
                   ) -> tuple[float, int, float]:
    """(period, relay delay, compute delay) of a follow run: the design's unless given."""
    h = (design.period or scenario.period) if period is None else period
    relay = design.relay_delay_steps if relay_delay is None else relay_delay
    comp = design.compute_delay_steps if compute_delay is None else compute_delay
    return h, relay, comp


def _follow_direction(scenario: Scenario, direction: np.ndarray | None) -> np.ndarray:
    """The unit push direction of a follow run (the scenario's push unless given)."""
    return push_direction_of(scenario) if direction is None else \
        np.asarray(direction, dtype=float) / float(np.linalg.norm(direction))


def _follow_report(scenario: Scenario, run: Trajectory, unit: np.ndarray, push_time: float,
                   h: float, relay: int, comp: float) -> dict[str, Any]:
    """What ``follow_speed`` returns, from its run."""
    complete = (not run.diverged) and run.t[-1] >= push_time - 0.5 * h
    e = scenario.tree.edge_array
    lengths = np.linalg.norm(run.x[:, e[:, 0]] - run.x[:, e[:, 1]], axis=-1)
    max_link = float(np.nanmax(lengths)) if lengths.size else 0.0
    kept = complete and max_link < scenario.radius
    speed = math.nan
    if kept:
        centroid = run.x.mean(axis=1) @ unit
        half = int(np.searchsorted(run.t, 0.5 * push_time))
        speed = float((centroid[-1] - centroid[half]) / (run.t[-1] - run.t[half]))
    return {'follow_speed': speed, 'links_kept': bool(kept), 'max_link_distance': max_link,
            'direction': unit.tolist(), 'push_time': push_time, 'period': h,
            'relay_delay_steps': relay, 'compute_delay_steps': comp}


def following_figure(scenario: Scenario, design: Design,
                     measured: dict[str, Any] | None = None) -> dict[str, Any]:
    """What ``design --json`` reports under ``following``: the measured follow speed along the
    scenario's push, the steady-state prediction, and the guaranteed margin of Theorem 1.
    ``measured``: the design's own ``follow_speed`` run when it was already made (the search
    confirms each candidate with it), else it is run here."""
    measured = dict(measured) if measured is not None else follow_speed(scenario, design)
    steady = steady_push_state(design, scenario.tree, scenario.f_bar *
                               push_direction_of(scenario))
    measured.update({
        'steady_state_speed': steady.speed if steady.converged else math.nan,
        'steady_state_max_link': steady.max_link if steady.converged else math.nan,
        'guaranteed_margin': design.psi_max - design.Vp0 - design.Delta,
        'definition': f'centroid speed along a constant f_bar push on slave 1 over the last '
                      f'half of a {push_time_text()} push from x(0) at rest, sampled as the '
                      'design runs (period, relay and compute delays)'})
    return measured


def push_time_text() -> str:
    """The push duration of the follow speed, as text."""
    return f'{FOLLOW_PUSH_TIME:g} s'


PUSH_ANGLE = math.radians(15.0)  # a push's force stays within this of its first direction


def run_follow_speed(t: np.ndarray, positions: np.ndarray, forces: np.ndarray) -> float:
    """The follow speed of a recorded run: the centroid's mean speed along the operator's force
    over the last half of the run's longest push (consecutive samples with the force on and
    within ``PUSH_ANGLE`` of the push's first direction, measured along the push's mean
    direction); NaN when the operator never pushed.

    The same figure as ``follow_speed`` when the run's push is a sustained f_bar push of
    ``FOLLOW_PUSH_TIME``, measured on whatever the run recorded (``metrics.json``). The angle
    matters for a driven run: velocity tracking turns the force a little every period (with
    the measured velocity of slave 1), so an exact direction would cut the push into pieces
    a period long; a profile's pieces differ by more (none of the shipped ones by less)."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(forces, dtype=float)
    if len(t) < 2:
        return math.nan
    norm = np.linalg.norm(f, axis=-1)
    on = norm > 0
    unit = np.where(on[:, None], f / np.where(on, norm, 1.0)[:, None], 0.0)
    cos_max = math.cos(PUSH_ANGLE)
    best, best_span, start = None, 0.0, None
    for k in range(len(t)):
        if not on[k]:
            start = None
            continue
        if start is None or unit[k] @ unit[start] < cos_max:
            start = k
        if t[k] - t[start] > best_span:
            best, best_span = (start, k), t[k] - t[start]
    if best is None:
        return math.nan
    first, last = best
    half = int(np.searchsorted(t, 0.5 * (t[first] + t[last])))
    if t[last] <= t[half]:
        return math.nan
    direction = unit[first:last + 1].sum(axis=0)
    direction /= np.linalg.norm(direction)
    centroid = np.asarray(positions, dtype=float).mean(axis=1) @ direction
    return float((centroid[last] - centroid[half]) / (t[last] - t[half]))

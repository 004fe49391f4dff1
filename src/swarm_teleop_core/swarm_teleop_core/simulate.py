"""Offline sampled-data simulation: the controller runs every period, the force is held (ZOH)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .controllers import SwarmController
from .el_plant import default_backend
from .physics import PhysicsBackend, PointMassBackend, substeps
from .scenario import Scenario
from .world.inbox import clip_force

ForceProfile = Callable[[float], np.ndarray]
# (t, x, v) -> operator force: an operator that reacts to the swarm (adversarial validation)
ForceFeedback = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Trajectory:
    """Samples at the control instants t_k = k h (k = 0..steps)."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    u: np.ndarray
    K: np.ndarray
    f: np.ndarray
    diverged: bool = False


def fractional_split(delay: float, period: float, timestep: float) -> tuple[int, float]:
    """An input delay of ``delay`` periods as (whole periods c, seconds a h of each step that
    still carry the previous step's force), a h rounded up to the physics ``timestep``."""
    if not delay >= 0:
        raise ValueError(f'compute_delay: must be non-negative, got {delay!r}')
    whole = int(np.floor(delay + 1e-9))
    part = (delay - whole) * period
    ticks = int(np.ceil(part / timestep - 1e-6)) if part > 1e-12 else 0
    return whole, min(period, ticks * timestep)


def simulate(scenario: Scenario, controller: SwarmController, period: float | None = None,
             duration: float | None = None, profile: ForceProfile | None = None,
             backend: PhysicsBackend | None = None, stop_distance: float | None = None,
             relay_delay: int = 0, compute_delay: float = 0,
             feedback: ForceFeedback | None = None,
             late: np.ndarray | None = None) -> Trajectory:
    """Run the sampled closed loop; stops early if the state diverges or a link exceeds
    ``stop_distance`` (to keep design searches cheap).

    Late data, as a network delivers it: the force held over step k is computed from each
    slave's own state of step k - ``compute_delay`` (realtime mode: 1) and its neighbours'
    positions of ``relay_delay`` steps before that (relays before t = 0 hold x(0)); while no
    force has been computed yet (k < compute_delay) the slaves apply none. ``feedback``, when
    given, replaces ``profile``: the operator force of step k from (t_k, x_k, v_k).

    ``late`` (bool, steps + 1 by N): intermittent lateness as the realtime world meets it
    (``world.pacer``): where ``late[k, i]``, slave i's force of step k missed the tick and the
    world holds its previous one, the force it computed one step earlier.

    A fractional ``compute_delay`` c + a (0 < a < 1; an input delay of a plant that does not
    wait, docs/design.md, "Realtime"): over step k the force computed from state k - c is
    applied for the last (1 - a) h only; for the first a h the slave still applies the force
    of step k - 1. a h is rounded up to the physics timestep (``fractional_split``)."""
    h = scenario.period if period is None else period
    total = scenario.duration if duration is None else duration
    force_at = scenario.operator_force if profile is None else profile
    if backend is None:
        backend = default_backend(scenario, h)  # point masses: exact, as before
        if scenario.point_masses_only and compute_delay % 1 > 1e-9:  # split on the timestep
            backend = PointMassBackend(scenario.masses, scenario.dim, scenario.timestep)
    substeps(h, backend.timestep)
    backend.reset(scenario.positions, scenario.velocities)
    steps = int(round(total / h))
    n, d = scenario.n_slaves, scenario.dim
    t = np.arange(steps + 1) * h
    xs, vs = np.full((steps + 1, n, d), np.nan), np.full((steps + 1, n, d), np.nan)
    us, Ks, fs = np.full((steps + 1, n, d), np.nan), np.full((steps + 1, n), np.nan), \
        np.zeros((steps + 1, d))
    diverged = False
    edges = scenario.tree.edge_array
    previous = np.zeros((n, d))  # each slave's force of the step before (``late``)
    whole, old_part = fractional_split(compute_delay, h, backend.timestep)
    applied = np.zeros((n, d))  # the forces applied over the step before (input delay)
    for k in range(steps + 1):
        x, v = backend.positions, backend.velocities
        xs[k], vs[k] = x, v
        own = k - whole
        if own < 0:
            u, K = np.zeros_like(x), np.zeros(n)
        elif relay_delay == 0 and whole == 0:
            u, K = controller(x, v)
        else:
            u, K = controller(xs[own], vs[own], xs[max(own - relay_delay, 0)])
        if late is not None and k < len(late):
            u, previous = np.where(late[k][:, None], previous, u), u
        f = clip_force(force_at(k * h) if feedback is None else feedback(k * h, x, v),
                       scenario.f_bar)
        us[k], Ks[k], fs[k] = u, K, f
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(x))):
            diverged = True
            break
        if stop_distance is not None:
            lengths = np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1)
            if np.any(lengths >= stop_distance):
                break
        if k == steps:
            break
        forces = u.copy()
        forces[0] += f
        if old_part > 0:  # the input delay's fraction: the last step's forces, then these
            held = applied.copy()
            held[0] += f
            backend.step(held, old_part)
        if old_part < h:
            backend.step(forces, h - old_part)
        applied = u
    last = k + 1
    return Trajectory(t[:last], xs[:last], vs[:last], us[:last], Ks[:last], fs[:last], diverged)

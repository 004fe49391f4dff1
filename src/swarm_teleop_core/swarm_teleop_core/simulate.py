"""Offline sampled-data simulation: the controller runs every period, the force is held (ZOH)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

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


@dataclass(frozen=True)
class Run:
    """One closed loop of ``simulate_many``: its controller and the ``simulate`` keywords
    that may differ between the loops of one batch."""

    controller: SwarmController
    duration: float
    profile: ForceProfile | None = None
    feedback: ForceFeedback | None = None
    late: np.ndarray | None = None


def _tiled_backend(scenario: Scenario, period: float, count: int) -> PhysicsBackend:
    """``count`` copies of the scenario's plant side by side (the slaves of copy c are
    c N .. c N + N - 1): point masses exactly, any other model by RK4 (``el_plant``)."""
    from .el_plant import ELBackend
    if scenario.point_masses_only:
        return PointMassBackend(np.tile(scenario.masses, count), scenario.dim, period)
    return ELBackend(list(scenario.slave_models) * count, scenario.dim, scenario.timestep)


def simulate_many(scenario: Scenario, runs: Sequence[Run], period: float | None = None,
                  stop_distance: float | None = None, relay_delay: int = 0,
                  compute_delay: float = 0) -> list[Trajectory]:
    """``simulate`` of several closed loops of one scenario at once: the plants of the loops
    still running are integrated as one stacked plant (one RK4 over all their slaves, so the
    per-step cost of a small swarm is paid once for the batch), each loop with its own
    controller, duration, operator and lateness. Each trajectory is the one ``simulate``
    returns for that loop alone (same steps, same early stops). A fractional
    ``compute_delay`` (an input delay that splits every step) runs each loop by
    ``simulate``."""
    if not runs:
        return []
    h = scenario.period if period is None else period
    if compute_delay % 1 > 1e-9:
        return [simulate(scenario, run.controller, period=h, duration=run.duration,
                         profile=run.profile, stop_distance=stop_distance,
                         relay_delay=relay_delay, compute_delay=compute_delay,
                         feedback=run.feedback, late=run.late) for run in runs]
    compute_delay = int(round(compute_delay))
    n, d = scenario.n_slaves, scenario.dim
    edges = scenario.tree.edge_array
    steps = [int(round(run.duration / h)) for run in runs]
    xs = [np.full((s + 1, n, d), np.nan) for s in steps]
    vs = [np.full((s + 1, n, d), np.nan) for s in steps]
    us = [np.full((s + 1, n, d), np.nan) for s in steps]
    Ks = [np.full((s + 1, n), np.nan) for s in steps]
    fs = [np.zeros((s + 1, d)) for s in steps]
    previous = [np.zeros((n, d)) for _ in runs]
    diverged = [False] * len(runs)
    last = [0] * len(runs)
    active = list(range(len(runs)))
    x_all = np.tile(np.asarray(scenario.positions, dtype=float), (len(runs), 1))
    v_all = np.tile(np.asarray(scenario.velocities, dtype=float), (len(runs), 1))
    size = len(active)
    backend = _tiled_backend(scenario, h, size)
    substeps(h, backend.timestep)
    backend.reset(x_all, v_all)
    k = 0
    while active:
        x_all, v_all = backend.positions, backend.velocities
        forces = np.zeros_like(x_all)
        going: list[int] = []
        for slot, m in enumerate(active):
            run = runs[m]
            x, v = x_all[slot * n:(slot + 1) * n], v_all[slot * n:(slot + 1) * n]
            xs[m][k], vs[m][k] = x, v
            own = k - compute_delay
            if own < 0:
                u, K = np.zeros_like(x), np.zeros(n)
            elif relay_delay == 0 and compute_delay == 0:
                u, K = run.controller(x, v)
            else:
                u, K = run.controller(xs[m][own], vs[m][own], xs[m][max(own - relay_delay, 0)])
            if run.late is not None and k < len(run.late):
                u, previous[m] = np.where(run.late[k][:, None], previous[m], u), u
            force_at = scenario.operator_force if run.profile is None else run.profile
            f = clip_force(force_at(k * h) if run.feedback is None else run.feedback(k * h, x, v),
                           scenario.f_bar)
            us[m][k], Ks[m][k], fs[m][k] = u, K, f
            last[m] = k + 1
            if not (np.all(np.isfinite(u)) and np.all(np.isfinite(x))):
                diverged[m] = True
                continue
            if stop_distance is not None:
                lengths = np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1)
                if np.any(lengths >= stop_distance):
                    continue
            if k == steps[m]:
                continue
            forces[slot * n:(slot + 1) * n] = u
            forces[slot * n] += f
            going.append(slot)
        if len(going) != len(active):  # drop the loops that ended: a smaller stacked plant
            keep = np.concatenate([np.arange(s * n, (s + 1) * n) for s in going]) \
                if going else np.zeros(0, dtype=int)
            active = [active[s] for s in going]
            x_all, v_all, forces = x_all[keep], v_all[keep], forces[keep]
            if not active:
                break
            size = len(active)
            backend = _tiled_backend(scenario, h, size)
            backend.reset(x_all, v_all)
        backend.step(forces, h)
        k += 1
    t = np.arange(max(steps, default=0) + 1) * h
    return [Trajectory(t[:last[m]], xs[m][:last[m]], vs[m][:last[m]], us[m][:last[m]],
                       Ks[m][:last[m]], fs[m][:last[m]], diverged[m]) for m in range(len(runs))]

"""Random scenarios for benchmarks and property tests: random trees obeying Assumption 1."""

from __future__ import annotations

from typing import Any

import numpy as np


def random_tree_scenario(rng: np.random.Generator, n_slaves: int, dim: int = 2,
                         radius: float = 1.0, epsilon_fraction: float = 0.28,
                         f_bar: float = 5.0, push_fraction: float = 1.0, push_time: float = 10.0,
                         duration: float = 20.0, period: float = 0.02,
                         timestep: float = 0.0005) -> dict[str, Any]:
    """A scenario mapping (the YAML format) with a random spanning tree.

    Slave k > 1 hangs off a uniformly chosen earlier slave at a random distance in
    (0.05, 0.98) (r - epsilon) and a random direction; masses are uniform in (0.5, 2); the
    operator pushes slave 1 with push_fraction * f_bar in a random direction for push_time.
    """
    epsilon = epsilon_fraction * radius
    parents = [int(rng.integers(0, k)) for k in range(1, n_slaves)]
    positions = np.zeros((n_slaves, dim))
    for k, parent in enumerate(parents, start=1):
        direction = rng.normal(size=dim)
        direction /= np.linalg.norm(direction)
        positions[k] = positions[parent] + rng.uniform(0.05, 0.98) * (radius - epsilon) * direction
    masses = rng.uniform(0.5, 2.0, size=n_slaves)
    push = rng.normal(size=dim)
    push *= push_fraction * f_bar / np.linalg.norm(push)
    return {
        'name': f'random_n{n_slaves}_d{dim}', 'dim': dim, 'radius': radius, 'epsilon': epsilon,
        'slaves': [{'mass': float(m), 'position': [float(v) for v in p]}
                   for m, p in zip(masses, positions)],
        'tree': [[parent + 1, k + 1] for k, parent in enumerate(parents, start=1)],
        'operator': {'f_bar': f_bar,
                     'profile': [{'until': push_time, 'force': [float(v) for v in push]},
                                 {'until': duration, 'force': [0.0] * dim}]},
        'control': {'period': period, 'design': 'auto'},
        'sim': {'duration': duration, 'timestep': timestep},
    }


def random_arm_scenario(rng: np.random.Generator, n_arms: int, n_links: int = 2,
                        radius: float = 0.6, epsilon: float = 0.15, f_bar: float = 1.0,
                        push_time: float = 6.0, duration: float = 12.0, period: float = 0.01,
                        timestep: float = 0.002) -> dict[str, Any]:
    """A scenario mapping of ``n_arms`` planar arms of ``n_links`` links (joint space) on a
    random spanning tree, as ``config/scenarios/arms_*.yaml`` (design benchmarks).

    Arm k > 1 hangs off a uniformly chosen earlier arm, its joint angles a random
    (0.05, 0.9) (r - epsilon) away in a random direction; link masses uniform in (0.4, 1.2),
    lengths in (0.2, 0.6), armatures in (0.02, 0.1); the operator pushes arm 1 with a
    torque of f_bar in a random direction for ``push_time``, then lets go.
    """
    parents = [int(rng.integers(0, k)) for k in range(1, n_arms)]
    angles = np.zeros((n_arms, n_links))
    angles[0] = rng.uniform(-0.3, 0.3, size=n_links)
    for k, parent in enumerate(parents, start=1):
        direction = rng.normal(size=n_links)
        direction /= np.linalg.norm(direction)
        angles[k] = angles[parent] + rng.uniform(0.05, 0.9) * (radius - epsilon) * direction
    slaves = []
    for q in angles:
        links = [{'mass': float(rng.uniform(0.4, 1.2)), 'length': float(rng.uniform(0.2, 0.6)),
                  'armature': float(rng.uniform(0.02, 0.1))} for _ in range(n_links)]
        slaves.append({'model': 'planar_arm', 'position': [float(v) for v in q],
                       'links': links})
    push = rng.normal(size=n_links)
    push *= f_bar / np.linalg.norm(push)
    return {
        'name': f'random_arms_{n_arms}x{n_links}', 'dim': n_links, 'radius': radius,
        'epsilon': epsilon, 'slaves': slaves,
        'tree': [[parent + 1, k + 1] for k, parent in enumerate(parents, start=1)],
        'operator': {'f_bar': f_bar,
                     'profile': [{'until': push_time, 'force': [float(v) for v in push]},
                                 {'until': duration, 'force': [0.0] * n_links}]},
        'control': {'period': period, 'design': 'auto'},
        'sim': {'duration': duration, 'timestep': timestep},
    }

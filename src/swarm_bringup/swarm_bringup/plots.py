"""The run's figures (PNG): links, energy, gains, speeds, trajectories."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from swarm_teleop_core.design import Design  # noqa: E402
from swarm_teleop_core.metrics import link_lengths, potential_series  # noqa: E402
from swarm_teleop_core.scenario import Scenario  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_run(series: dict[str, np.ndarray], scenario: Scenario, design: Design, out: Path,
             title: str) -> list[Path]:
    """Write every figure of a run into ``out``; returns the paths."""
    t, x, v, K = series['t'], series['x'], series['v'], series['K']
    tree, r = scenario.tree, scenario.radius
    paths = []

    fig, ax = plt.subplots(figsize=(8, 4.5))
    lengths = link_lengths(x, tree)
    for k, (i, j) in enumerate(tree.edges):
        ax.plot(t, lengths[:, k], label=f'{i + 1}-{j + 1}')
    ax.axhline(r, color='red', linestyle='--', label='r')
    ax.axhline(r - scenario.epsilon, color='grey', linestyle=':', label='r - epsilon')
    ax.set(xlabel='sim time [s]', ylabel='|x_i - x_j| [m]', title=f'{title}: tree link lengths')
    ax.legend(ncol=4, fontsize=8)
    paths.append(_save(fig, out / 'links.png'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    vp = potential_series(x, tree, design.P, design.Q, design.r)
    ax.plot(t, np.where(np.isfinite(vp), vp, np.nan), label='V_p(t)  (3)')
    ax.axhline(design.Vp0 + design.Delta, color='orange', linestyle='--',
               label='V_p(0) + Delta  (Theorem 1)')
    ax.axhline(design.psi_max, color='red', linestyle='--', label='psi_max = P r^2 / Q')
    ax.set(xlabel='sim time [s]', ylabel='energy', title=f'{title}: link potential energy')
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / 'energy.png'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(scenario.n_slaves):
        ax.plot(t, K[:, i], label=f'K_{i + 1}')
    ax.set(xlabel='sim time [s]', ylabel='K_i(t)', title=f'{title}: coupling gains (22)/(24)')
    ax.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out / 'gains.png'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    speeds = np.linalg.norm(v, axis=-1)
    for i in range(scenario.n_slaves):
        ax.plot(t, speeds[:, i], label=f'slave {i + 1}')
    ax.set(xlabel='sim time [s]', ylabel='|xdot_i| [m/s]', title=f'{title}: speeds')
    ax.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out / 'speeds.png'))

    projections = [(0, 1)] if scenario.dim == 2 else [(0, 1), (0, 2), (1, 2)]
    fig, axes = plt.subplots(1, len(projections), figsize=(7 * len(projections), 5.5),
                             squeeze=False)
    for ax, (a, b) in zip(axes[0], projections):
        for i in range(scenario.n_slaves):
            ax.plot(x[:, i, a], x[:, i, b], linewidth=1, color='C0' if i else 'C3')
        for frame, style in ((0, 'k:'), (-1, 'k-')):
            for i, j in tree.edges:
                ax.plot(x[frame, [i, j], a], x[frame, [i, j], b], style, linewidth=1)
        ax.scatter(x[0, :, a], x[0, :, b], marker='o', facecolors='none', edgecolors='k',
                   label='start')
        ax.scatter(x[-1, :, a], x[-1, :, b], marker='o', color='k', label='end')
        ax.set(xlabel='xyz'[a] + ' [m]', ylabel='xyz'[b] + ' [m]', aspect='equal',
               title=f'{title}: trajectories (slave 1 red)')
        ax.legend(fontsize=8)
    paths.append(_save(fig, out / 'trajectories.png'))
    return paths

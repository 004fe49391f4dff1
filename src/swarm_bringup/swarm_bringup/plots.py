"""The run's figures, for papers: PNG (300 dpi), SVG and PDF of links, energy, gains, effort,
speeds and trajectories."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from swarm_teleop_core.design import Design  # noqa: E402
from swarm_teleop_core.metrics import link_lengths, potential_series  # noqa: E402
from swarm_teleop_core.scenario import Scenario  # noqa: E402

FORMATS = ('png', 'svg', 'pdf')
RUN_FIGURES = ('links', 'energy', 'gains', 'effort', 'speeds', 'trajectories')
DPI = 300


def slave_colours(n: int) -> list:
    """One colour per slave: slave 1 red, the others from a palette without red."""
    cmap = plt.get_cmap('tab10' if n <= 10 else 'tab20')
    reds = {3} if cmap.N == 10 else {6, 7}
    others = [cmap(k) for k in range(cmap.N) if k not in reds]
    return ['tab:red'] + [others[k % len(others)] for k in range(n - 1)]


def _save(fig, out: Path, name: str) -> Path:
    """Every format of one figure; returns the PNG's path."""
    fig.tight_layout()
    for fmt in FORMATS:
        fig.savefig(out / f'{name}.{fmt}', dpi=DPI)
    plt.close(fig)
    return out / f'{name}.png'


def plot_run(series: dict[str, np.ndarray], scenario: Scenario, design: Design, out: Path,
             title: str) -> list[Path]:
    """Write every figure of a run into ``out``; returns the PNG paths."""
    t, x, v, K = series['t'], series['x'], series['v'], series['K']
    tree, r, n = scenario.tree, scenario.radius, scenario.n_slaves
    colours = slave_colours(n)
    paths = []

    fig, ax = plt.subplots(figsize=(8, 4.5))
    lengths = link_lengths(x, tree)
    for k, (i, j) in enumerate(tree.edges):
        ax.plot(t, lengths[:, k], label=f'{i + 1}-{j + 1}')
    ax.axhline(r, color='red', linestyle='--', label='r')
    ax.axhline(r - scenario.epsilon, color='grey', linestyle=':', label='r - epsilon')
    ax.set(xlabel='sim time [s]', ylabel='|x_i - x_j| [m]', title=f'{title}: tree link lengths')
    ax.legend(ncol=4, fontsize=8)
    paths.append(_save(fig, out, 'links'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    vp = potential_series(x, tree, design.P, design.Q, design.r)
    ax.semilogy(t, np.where(np.isfinite(vp) & (vp > 0), vp, np.nan), label='V_p(t)  (3)')
    ax.axhline(design.Vp0 + design.Delta, color='orange', linestyle='--',
               label='V_p(0) + Delta  (Theorem 1)')
    ax.axhline(design.psi_max, color='red', linestyle='--', label='psi_max = P r^2 / Q')
    ax.set(xlabel='sim time [s]', ylabel='energy (log scale)',
           title=f'{title}: link potential energy and its bound')
    ax.legend(fontsize=8)
    paths.append(_save(fig, out, 'energy'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(n):
        ax.plot(t, K[:, i], color=colours[i], label=f'K_{i + 1}')
    ax.set(xlabel='sim time [s]', ylabel='K_i(t)', title=f'{title}: coupling gains (22)/(24)')
    ax.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out, 'gains'))

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    top.plot(t, np.linalg.norm(series['f'], axis=-1), color='k', label='|f|')
    top.axhline(scenario.f_bar, color='red', linestyle='--', label='f_bar')
    top.set(ylabel='operator force [N]', title=f'{title}: operator force and control effort')
    top.legend(fontsize=8)
    effort = series.get('u_norm', np.full((len(t), n), np.nan))
    for i in range(n):
        bottom.plot(t, effort[:, i], color=colours[i], label=f'|u_{i + 1}|')
    bottom.set(xlabel='sim time [s]', ylabel='|u_i| [N]')
    bottom.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out, 'effort'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    speeds = np.linalg.norm(v, axis=-1)
    for i in range(n):
        ax.plot(t, speeds[:, i], color=colours[i], label=f'slave {i + 1}')
    ax.set(xlabel='sim time [s]', ylabel='|xdot_i| [m/s]', title=f'{title}: speeds')
    ax.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out, 'speeds'))

    paths.append(_trajectories(x, scenario, colours, out, title))
    return paths


def _trajectories(x: np.ndarray, scenario: Scenario, colours: list, out: Path,
                  title: str) -> Path:
    """Paths with ids (at the start), start (open) and end (filled) marks, the tree at both,
    and circles of radius r around every slave at the start and at the end."""
    tree, r, n = scenario.tree, scenario.radius, scenario.n_slaves
    projections = [(0, 1)] if scenario.dim == 2 else [(0, 1), (0, 2), (1, 2)]
    fig, axes = plt.subplots(1, len(projections), figsize=(6.5 * len(projections), 5.5),
                             squeeze=False)
    for ax, (a, b) in zip(axes[0], projections):
        for frame, style, alpha in ((0, ':', 0.25), (-1, '-', 0.35)):
            for i in range(n):
                ax.add_patch(plt.Circle((x[frame, i, a], x[frame, i, b]), r, fill=False,
                                        color=colours[i], linestyle=style, alpha=alpha,
                                        linewidth=0.8))
            for i, j in tree.edges:
                ax.plot(x[frame, [i, j], a], x[frame, [i, j], b], 'k' + style, linewidth=1)
        for i in range(n):
            ax.plot(x[:, i, a], x[:, i, b], color=colours[i], linewidth=1.2,
                    label=f'slave {i + 1}')
            ax.scatter(x[0, i, a], x[0, i, b], marker='o', facecolors='none',
                       edgecolors=colours[i], zorder=3)
            ax.scatter(x[-1, i, a], x[-1, i, b], marker='o', color=colours[i], zorder=3)
            ax.annotate(str(i + 1), (x[0, i, a], x[0, i, b]), textcoords='offset points',
                        xytext=(4, 4), fontsize=8, color=colours[i])
        ax.set(xlabel='xyz'[a] + ' [m]', ylabel='xyz'[b] + ' [m]',
               title=f'{title}: trajectories (o start, filled end; circles: radius r)')
        ax.set_aspect('equal', adjustable='datalim')
        ax.autoscale_view()
        ax.legend(fontsize=7, ncol=2 if n > 6 else 1)
    return _save(fig, out, 'trajectories')


def comparison_figure(runs: list[tuple[str, dict[str, np.ndarray]]], radius: float,
                      out: Path) -> Path:
    """Several runs side by side: largest link length against r, displacement along f and the
    largest K_i(t) (``compare``)."""
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.5), sharex=True)
    for label, c in runs:
        axes[0].plot(c['t'], c['max_link'], label=label)
        axes[1].plot(c['t'], c['along_f'], label=label)
        if np.isfinite(c['max_K']).any():
            axes[2].plot(c['t'], c['max_K'], label=label)
    axes[0].axhline(radius, color='k', linestyle='--', linewidth=1, label='r')
    axes[0].set_ylabel('max link length [m]')
    axes[1].set_ylabel('centroid along f [m]')
    axes[2].set_ylabel('max K_i(t)')
    axes[2].set_xlabel('t [s]')
    axes[2].set_yscale('log')
    axes[0].legend(fontsize='small')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, out, 'comparison')

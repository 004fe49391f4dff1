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


def push_intervals(t: np.ndarray, f: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) sim times of the stretches in which the operator force is not zero."""
    pushing = np.linalg.norm(f, axis=-1) > 0
    if not pushing.any():
        return []
    edges = np.flatnonzero(np.diff(np.r_[0, pushing.astype(int), 0]))
    last = len(t) - 1
    return [(float(t[a]), float(t[min(b, last)])) for a, b in zip(edges[::2], edges[1::2])]


def _mark_pushes(ax, spans: list[tuple[float, float]]) -> None:
    """Shade where the operator pushes (one legend entry)."""
    for k, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color='tab:orange', alpha=0.12, linewidth=0,
                   label='operator pushing' if k == 0 else None)


def _transient_end(t: np.ndarray) -> float:
    """Where the zoom on the start of a run ends: 1 s, or a tenth of a short run."""
    return float(min(1.0, 0.1 * (t[-1] - t[0])) + t[0]) if len(t) else 1.0


def plot_run(series: dict[str, np.ndarray], scenario: Scenario, design: Design, out: Path,
             title: str) -> list[Path]:
    """Write every figure of a run into ``out``; returns the PNG paths. The gains figure is
    left out for a controller without adaptive gains (a baseline): no empty panels."""
    t, x, v, K = series['t'], series['x'], series['v'], series['K']
    tree, r, n = scenario.tree, scenario.radius, scenario.n_slaves
    unit = scenario.unit  # m for point masses, rad for joint-space arms (the model's)
    colours = slave_colours(n)
    pushes = push_intervals(t, series['f'])
    paths = []

    fig, ax = plt.subplots(figsize=(8, 4.5))
    lengths = link_lengths(x, tree)
    _mark_pushes(ax, pushes)
    for k, (i, j) in enumerate(tree.edges):
        ax.plot(t, lengths[:, k], label=f'{i + 1}-{j + 1}')
    ax.axhline(r, color='red', linestyle='--', label=f'r = {r:g} {unit}')
    ax.axhline(r - scenario.epsilon, color='grey', linestyle=':', label='r - epsilon')
    ax.set(xlabel='sim time [s]', ylabel=f'|x_i - x_j| [{unit}]',
           title=f'{title}\ntree link lengths')
    ax.legend(ncol=4, fontsize=8)
    paths.append(_save(fig, out, 'links'))

    paths.append(_energy(t, x, scenario, design, pushes, out, title))

    if np.isfinite(K).any():
        fig, (early, whole) = plt.subplots(1, 2, figsize=(10, 4.5), sharey=True,
                                           gridspec_kw={'width_ratios': [1, 2]})
        zoom = t <= _transient_end(t)
        for ax, mask, what in ((early, zoom, f'first {_transient_end(t) - t[0]:.2g} s'),
                               (whole, slice(None), 'whole run')):
            _mark_pushes(ax, pushes)
            for i in range(n):
                ax.plot(t[mask], K[mask, i], color=colours[i], label=f'K_{i + 1}')
            ax.set(xlabel='sim time [s]', title=what)
            ax.grid(True, alpha=0.3)
        early.set_xlim(t[0], _transient_end(t))
        early.set_ylabel('K_i(t)')
        whole.legend(ncol=3, fontsize=8)
        fig.suptitle(f'{title}\ncoupling gains (22)/(24)')
        paths.append(_save(fig, out, 'gains'))

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _mark_pushes(top, pushes)
    top.plot(t, np.linalg.norm(series['f'], axis=-1), color='k', label='|f|')
    top.axhline(scenario.f_bar, color='red', linestyle='--', label=f'f_bar = {scenario.f_bar:g}')
    top.set(ylabel='operator force [N]', title=f'{title}\noperator force and control effort')
    top.legend(fontsize=8)
    effort = series.get('u_norm', np.full((len(t), n), np.nan))
    _mark_pushes(bottom, pushes)
    for i in range(n):
        bottom.plot(t, effort[:, i], color=colours[i], label=f'|u_{i + 1}|')
    bottom.set(xlabel='sim time [s]', ylabel='|u_i| [N]')
    bottom.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out, 'effort'))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    _mark_pushes(ax, pushes)
    speeds = np.linalg.norm(v, axis=-1)
    for i in range(n):
        ax.plot(t, speeds[:, i], color=colours[i], label=f'slave {i + 1}')
    ax.set(xlabel='sim time [s]', ylabel=f'|xdot_i| [{unit}/s]', title=f'{title}\nspeeds')
    ax.legend(ncol=3, fontsize=8)
    paths.append(_save(fig, out, 'speeds'))

    paths.append(_trajectories(x, scenario, colours, out, title))
    return paths


def _energy(t: np.ndarray, x: np.ndarray, scenario: Scenario, design: Design,
            pushes: list[tuple[float, float]], out: Path, title: str) -> Path:
    """V_p(t) of (3) on a linear axis against its bound V_p(0) + Delta, both with their values;
    psi_max (usually far above) is drawn when it fits and stated otherwise."""
    vp = potential_series(x, scenario.tree, design.P, design.Q, design.r)
    bound, top_value = design.Vp0 + design.Delta, design.psi_max
    finite = vp[np.isfinite(vp)]
    peak = float(finite.max()) if finite.size else bound
    fig, ax = plt.subplots(figsize=(8, 4.5))
    _mark_pushes(ax, pushes)
    ax.plot(t, vp, label=f'V_p(t)  (3), max {peak:.4g} J')
    ax.axhline(bound, color='orange', linestyle='--',
               label=f'V_p(0) + Delta = {bound:.4g} J  (Theorem 1)')
    ceiling = 1.2 * max(peak, bound)
    if top_value <= 1.5 * ceiling:
        ax.axhline(top_value, color='red', linestyle='--',
                   label=f'psi_max = P r^2 / Q = {top_value:.4g} J')
        ceiling = 1.1 * top_value
    else:
        ax.text(0.99, 0.97, f'psi_max = P r^2 / Q = {top_value:.4g} J (off the axis, '
                f'{top_value / bound:.3g} x the bound)', transform=ax.transAxes, ha='right',
                va='top', fontsize=8, color='red')
    ax.set_ylim(0.0, ceiling)
    ax.set(xlabel='sim time [s]', ylabel='energy [J]',
           title=f'{title}\nlink potential energy and its bound')
    ax.legend(fontsize=8, loc='lower right')
    return _save(fig, out, 'energy')


def _trajectories(x: np.ndarray, scenario: Scenario, colours: list, out: Path,
                  title: str) -> Path:
    """Paths with ids (at the start), start (open) and end (filled) marks, the tree at both,
    and circles of radius r around every slave at the start and at the end."""
    tree, r, n = scenario.tree, scenario.radius, scenario.n_slaves
    unit = scenario.unit
    names = axis_names(scenario)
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
        ax.set(xlabel=f'{names[a]} [{unit}]', ylabel=f'{names[b]} [{unit}]')
        ax.set_title(f'{title}\ntrajectories (o start, filled end; circles: radius r = '
                     f'{r:g} {unit})', fontsize=10)
        ax.set_aspect('equal', adjustable='datalim')
        ax.autoscale_view()
        ax.legend(fontsize=7, ncol=2 if n > 6 else 1)
    return _save(fig, out, 'trajectories')


def axis_names(scenario: Scenario) -> list[str]:
    """The names of the coordinates: x, y, z in metres; joint 1, 2, ... in joint space."""
    if scenario.unit == 'm':
        return list('xyz')
    return [f'joint {k + 1}' for k in range(scenario.dim)]


def comparison_figure(runs: list[tuple[str, dict[str, np.ndarray]]], radius: float,
                      out: Path, unit: str = 'm') -> Path:
    """Several runs side by side: largest link length against r, displacement along f and the
    largest K_i(t) (``compare``)."""
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.5), sharex=True)
    for label, c in runs:
        axes[0].plot(c['t'], c['max_link'], label=label)
        axes[1].plot(c['t'], c['along_f'], label=label)
        if np.isfinite(c['max_K']).any():
            axes[2].plot(c['t'], c['max_K'], label=label)
    axes[0].axhline(radius, color='k', linestyle='--', linewidth=1, label='r')
    axes[0].set_ylabel(f'max link length [{unit}]')
    axes[1].set_ylabel(f'centroid along f [{unit}]')
    axes[2].set_ylabel('max K_i(t)')
    axes[2].set_xlabel('t [s]')
    axes[2].set_yscale('log')
    axes[0].legend(fontsize='small')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, out, 'comparison')

"""The run figures: push intervals marked, bounds with their values, no empty panels."""

from __future__ import annotations

import numpy as np

from swarm_bringup.plots import plot_run, push_intervals
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.scenario import load_scenario

from tests.integration.harness import DEFAULT_SCENARIO


def test_push_intervals_are_the_stretches_of_nonzero_force():
    t = np.arange(10) * 0.5
    f = np.zeros((10, 2))
    f[2:5, 0] = 1.0
    f[8:, 1] = -2.0
    assert push_intervals(t, f) == [(1.0, 2.5), (4.0, 4.5)]
    assert push_intervals(t, np.zeros((10, 2))) == []


def _series(scenario, with_gains: bool) -> dict:
    steps, n, d = 60, scenario.n_slaves, scenario.dim
    t = np.arange(steps) * 0.05
    x = scenario.positions[None] + 0.001 * t[:, None, None]
    f = np.zeros((steps, d))
    f[10:30, 0] = scenario.f_bar
    K = np.ones((steps, n)) if with_gains else np.full((steps, n), np.nan)
    return {'t': t, 'x': x, 'v': np.zeros_like(x), 'K': K, 'f': f,
            'u_norm': np.ones((steps, n))}


def test_a_baseline_without_adaptive_gains_gets_no_empty_gains_figure(tmp_path):
    scenario = load_scenario(DEFAULT_SCENARIO)
    design = make_design(scenario)
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    with_gains = plot_run(_series(scenario, True), scenario, design, tmp_path / 'a', 'run')
    without = plot_run(_series(scenario, False), scenario, design, tmp_path / 'b', 'baseline')
    assert {p.stem for p in with_gains} == {'links', 'energy', 'gains', 'effort', 'speeds',
                                            'trajectories'}
    assert {p.stem for p in without} == {p.stem for p in with_gains} - {'gains'}
    assert not (tmp_path / 'b' / 'gains.png').exists()
    svg = (tmp_path / 'a' / 'energy.svg').read_text()
    assert f'{design.Vp0 + design.Delta:.4g} J' in svg  # the bound, with its value
    assert 'operator pushing' in (tmp_path / 'a' / 'links.svg').read_text()


def test_a_joint_space_swarm_is_labelled_in_rad_and_a_point_mass_swarm_in_m(
        tmp_path, monkeypatch):
    """The unit comes from the slave model (Scenario.unit): the arms' coordinates are joint
    angles, so their link lengths, r, speeds and trajectory axes are in rad."""
    from pathlib import Path
    from swarm_bringup import plots
    root = Path(__file__).resolve().parents[2]
    arms = load_scenario(root / 'config' / 'scenarios' / 'arms_2link.yaml')
    points = load_scenario(DEFAULT_SCENARIO)
    design = make_design(points)  # only its numbers are drawn (V_p, its bound)
    labels: dict[str, list[str]] = {}

    def record(fig, out, name):
        texts = [(ax.get_xlabel(), ax.get_ylabel(), ax.get_title()) for ax in fig.axes]
        legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes
                   if ax.get_legend()]
        labels[name] = [text for group in texts + legends for text in group]
        plots.plt.close(fig)
        return out / f'{name}.png'
    monkeypatch.setattr(plots, '_save', record)
    assert arms.unit == 'rad' and points.unit == 'm'
    plot_run(_series(arms, True), arms, design, tmp_path, 'arms')
    assert '|x_i - x_j| [rad]' in labels['links'] and f'r = {arms.radius:g} rad' in \
        labels['links']
    assert '|xdot_i| [rad/s]' in labels['speeds']
    assert 'joint 1 [rad]' in labels['trajectories'] and 'joint 2 [rad]' in \
        labels['trajectories']
    assert not any('[m]' in text for name in ('links', 'speeds', 'trajectories')
                   for text in labels[name])
    plot_run(_series(points, True), points, design, tmp_path, 'points')
    assert '|x_i - x_j| [m]' in labels['links'] and 'x [m]' in labels['trajectories']


def test_the_metric_definitions_read_in_the_models_unit():
    from swarm_teleop_core.metrics import DEFINITIONS, definitions
    assert definitions('m') == DEFINITIONS
    rad = definitions('rad')
    assert rad['max_link_distance'].startswith('rad:') and '[rad]' in rad['links']
    assert rad['follow_speed'].startswith('rad/s:') and rad['K_max'] == DEFINITIONS['K_max']
    assert not any(text.startswith('m:') or '[m]' in text for text in rad.values())

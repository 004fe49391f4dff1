"""The runner's status line: the smallest margin is the run's, not the current step's."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np

from swarm_bringup.progress import Progress
from swarm_teleop_core.scenario import load_scenario

from tests.integration.harness import DEFAULT_SCENARIO


def _links(margins: list[float]) -> np.ndarray:
    margins = np.array(margins)
    return np.c_[1.0 - margins, margins, margins > 0]


def test_the_smallest_margin_is_the_smallest_over_the_run():
    scenario = load_scenario(DEFAULT_SCENARIO)
    out = io.StringIO()
    progress = Progress(scenario, stream=out)
    data = SimpleNamespace(last_status={'sim_time': 1.0}, last_links=_links([0.5] * 5),
                           safety_status=None)
    for margins in ([0.5, 0.4, 0.6, 0.7, 0.8], [0.9, 0.293, 0.9, 0.9, 0.9],
                    [1.0, 1.0, 1.0, 1.0, 1.0]):  # a world that does not count it
        data.last_links = _links(margins)
        progress.watch(data, data.last_links)
    progress.show(data, 2.0, force=True)
    line = out.getvalue()
    assert 'smallest margin 0.293 m' in line and 'links in range 5/5' in line
    assert f'/ {scenario.duration:.2f} s' in line
    # the world's own count over every step wins over what the samples saw
    data.last_status['smallest_margin'] = 0.25
    progress.show(data, 3.0, force=True)
    assert 'smallest margin 0.250 m' in out.getvalue()


def test_an_open_ended_session_shows_its_command_and_a_slowed_world():
    scenario = load_scenario(DEFAULT_SCENARIO)
    out = io.StringIO()
    progress = Progress(scenario, stream=out, duration=0.0)
    progress.command = lambda: 'command v = [+0.50, +0.00] m/s'
    data = SimpleNamespace(last_status={'sim_time': 3.0, 'real_time_factor': 0.49},
                           last_links=None, safety_status=None)
    progress.show(data, 3.0, force=True)
    line = out.getvalue()
    assert 't =    3.00 / open |' in line and 'smallest margin - m' in line
    # no link table yet: starting, not "0 links in range"
    assert 'starting: waiting for the world' in line and 'links in range' not in line
    assert 'real-time factor 0.49' in line and line.rstrip().endswith('m/s')


def test_the_status_line_shows_the_estop_and_a_scaled_operator_force():
    scenario = load_scenario(DEFAULT_SCENARIO)
    for status, shown in ((SimpleNamespace(stopped=True, reason='no fresh pose of slaves 2',
                                           operator_scale=0.0),
                           'E-STOP: no fresh pose of slaves 2'),
                          (SimpleNamespace(stopped=False, reason='running',
                                           operator_scale=0.25),
                           'operator force x0.25 (margin)')):
        out = io.StringIO()
        data = SimpleNamespace(last_status={'sim_time': 1.0}, last_links=_links([0.5] * 5),
                               safety_status=status)
        Progress(scenario, stream=out).show(data, 1.0, force=True)
        assert shown in out.getvalue()

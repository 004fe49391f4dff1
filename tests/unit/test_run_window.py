"""A non-simulated plant's figures count from the start signal, as a simulated run's: its run
clock counts from the nodes' start (its epoch), so the runner records the run's window
(``rundata.run_window``). The series keep the start-up (the robots move under the law before
the start signal: negative t) and leave out the shut-down; the neighbour reports of both are
left out (states not flowing yet, nodes ending)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_bringup.rundata import run_window, RunData
from swarm_teleop_core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / 'config' / 'scenarios' / 'unicycles.yaml')
SECOND = 1_000_000_000


def test_the_window_starts_on_the_first_period_after_the_start_signal() -> None:
    h = int(round(SCENARIO.period * SECOND))
    epoch = 1_700_000_000 * SECOND
    signal = epoch + 11 * SECOND + h // 3  # between two periods of the run clock
    window = run_window(signal, epoch, SCENARIO.period, 6.0)
    start, end = int(window['start_ns']), int(window['end_ns'])
    assert start % h == 0 and 0 < start - (signal - epoch) <= h
    assert end - start == 6 * SECOND
    on_grid = run_window(epoch + 40 * h, epoch, SCENARIO.period, 0.0)
    assert on_grid == {'start_ns': str(40 * h), 'end_ns': ''}  # no duration: no end


def _data(start_ns: int = 0, end_ns: int | None = None) -> RunData:
    """Samples every period from 0 to 10 s of the run clock, a neighbour lost at 1 s (before
    the start) and back at 5 s, lost again at 9.5 s (after the end)."""
    data = RunData(SCENARIO, start_ns=start_ns, end_ns=end_ns)
    h = int(round(SCENARIO.period * SECOND))
    n, d = SCENARIO.n_slaves, SCENARIO.dim
    for k in range(int(10 * SECOND / h) + 1):
        data.positions[k * h] = np.full((n, d), k * 1e-3)
        data.velocities[k * h] = np.zeros((n, d))
    for t, status in ((1.0, 'lost'), (5.0, 'back'), (9.5, 'lost')):
        data.neighbour_reports.append({'reporter': 'slave_1', 'neighbour': 'slave_2',
                                       'status': status, 'sim_time': t})
    return data


def test_a_simulated_run_counts_every_sample() -> None:
    data = _data()
    t = data.series()['t']
    assert t[0] == 0.0 and t[-1] == pytest.approx(10.0)
    assert data.run_neighbour_reports() == data.neighbour_reports


def test_a_plant_run_counts_from_its_start_and_ends_with_its_duration() -> None:
    data = _data(start_ns=3 * SECOND, end_ns=9 * SECOND)
    series = data.series()
    assert series['t'][0] == -3.0 and series['t'][-1] == pytest.approx(6.0)
    zero = int(np.flatnonzero(series['t'] == 0.0)[0])
    np.testing.assert_allclose(series['x'][zero], 3.0 / SCENARIO.period * 1e-3)
    reports = data.run_neighbour_reports()
    assert [(r['status'], r['sim_time']) for r in reports] == [('back', 2.0)]
    assert data.left_out_reports() == 2
    assert data.in_window(np.array([2, 3, 9, 10]) * SECOND).tolist() == \
        [False, True, True, False]


def test_the_supervisor_s_events_are_dated_from_the_start() -> None:
    events = [{'event': 'node_died', 'node': 'slave_2', 'sim_time': 4.5,
               'noticed_at_sim_time': 4.75, 'wall_time': 20.0}, {'event': 'interrupted'}]
    assert _data().run_events(events) == events
    moved = _data(start_ns=3 * SECOND).run_events(events)
    assert moved[0] == {**events[0], 'sim_time': 1.5, 'noticed_at_sim_time': 1.75}
    assert moved[1] == events[1]


def test_the_progress_line_of_a_plant_counts_from_the_start() -> None:
    import io
    from swarm_bringup.progress import Progress
    data = _data()
    data.last_status = {'sim_time': 12.5}
    lines = []
    for from_start, start_ns in ((False, 0), (True, 0), (True, 10 * SECOND)):
        data.start_ns = start_ns
        out = io.StringIO()
        Progress(SCENARIO, stream=out, duration=6.0, from_start=from_start).show(
            data, 1.0, force=True)
        lines.append(out.getvalue())
    assert lines[0].startswith('t =   12.50 / 6.00 s')  # a simulator's clock: as it is
    assert lines[1].startswith('t =    0.00 / 6.00 s')  # a plant before its start signal
    assert lines[2].startswith('t =    2.50 / 6.00 s')

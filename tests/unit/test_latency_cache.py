"""The latency a realtime design covers: measured per host and layout, cached, refreshed;
the fractional input delay of a plant; the run's own figure against what was covered."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from swarm_bringup import latency_cache
from swarm_bringup.cli import build_parser
from swarm_bringup.report import latency_report
from swarm_bringup.runconfig import RunConfig, UsageError
from swarm_teleop_core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / 'config' / 'scenarios' / 'default.yaml'
UNICYCLES = ROOT / 'config' / 'scenarios' / 'unicycles.yaml'


def _config(tmp_path, *argv, scenario=DEFAULT):
    args = build_parser().parse_args([str(scenario), '--out', str(tmp_path / 'out'), *argv])
    return RunConfig.from_args(args, environ={'ROS_DOMAIN_ID': '42'})


def test_the_cache_keeps_the_last_runs_of_a_layout_and_forgets_old_ones():
    layout = latency_cache.layout_of(6, 0.02, 3, {0: (1, 2, 3, 4, 5, 6)}, 'rmw', 'events',
                                     'sim', host='h')
    assert latency_cache.measured(layout) is None
    for k, p99 in enumerate([9.0, 14.0, 11.0]):
        latency_cache.record(layout, p99, p99 / 2, f'run {k}', now=1000.0 + k)
    got = latency_cache.measured(layout, now=1003.0)
    assert got == latency_cache.Measured(0.011, 0.0055, 3)  # the median p99 of the runs
    latency_cache.record(layout, 233.0, 20.0, 'a loaded run', now=1003.5)
    got = latency_cache.measured(layout, now=1004.0)  # one outlier does not decide
    assert got == latency_cache.Measured(0.014, 0.007, 4)  # upper median of 9, 11, 14, 233
    for k in range(latency_cache.KEPT_RUNS):  # refreshed: the old runs drop out
        latency_cache.record(layout, 5.0, 2.0, 'new', now=2000.0 + k)
    kept = latency_cache.KEPT_RUNS
    assert latency_cache.measured(layout, now=2010.0) == latency_cache.Measured(0.005, 0.002,
                                                                                kept)
    assert latency_cache.measured(layout, now=2010.0 + latency_cache.MAX_AGE_S) is None
    other = {**layout, 'slaves_per_process': 1}
    assert latency_cache.measured(other, now=2010.0) is None
    next(latency_cache.cache_dir().glob('*.json')).write_text('{not json')
    assert latency_cache.measured(layout, now=2010.0) is None


def test_a_realtime_design_covers_the_measured_latency_with_the_margin(tmp_path):
    config = _config(tmp_path, '--mode', 'realtime')
    assert config.design_latency['source'] == 'assumed'
    assert config.design_latency['covered_s'] == pytest.approx(0.0186)
    assert config.compute_delay_steps == 0 and config.covered_lateness_steps == 1
    latency_cache.record(config.latency_layout, 30.0, 8.0, 'earlier run')
    again = _config(tmp_path, '--mode', 'realtime')
    assert again.design_latency['source'] == 'measured'
    assert again.design_latency['covered_s'] == pytest.approx(1.25 * 0.030 + 0.002)
    # 39.5 ms, more than h: the pacer slows the simulated world, no sustained delay
    assert again.compute_delay_steps == 0 and again.covered_lateness_steps == 1
    assert again.expected_real_time_factor == pytest.approx(0.02 / 0.0395)
    assert config.expected_real_time_factor == 1.0
    other = _config(tmp_path, '--mode', 'realtime', '--slaves-per-process', '1')
    assert other.design_latency['source'] == 'assumed'  # another layout: not measured
    declared = _config(tmp_path, '--mode', 'realtime', '--latency', '0.005')
    assert declared.design_latency == {'source': 'declared', 'p99_s': 0.005,
                                       'covered_s': pytest.approx(0.00825), 'runs': 0}
    assert _config(tmp_path).design_latency['source'] == 'assumed'  # lockstep: not looked up
    assert _config(tmp_path).compute_delay_steps == 0


def test_an_emulated_plant_is_designed_for_a_fractional_input_delay(tmp_path):
    config = _config(tmp_path, '--plant', 'emulated', scenario=UNICYCLES)
    parts = config.input_delay_parts
    assert parts == {'motion_capture': 0.02, 'sampling': pytest.approx(0.03),
                     'command': pytest.approx(0.02), 'response': 0.0}
    assert config.compute_delay_steps == pytest.approx(3.5)  # 70 ms over 20 ms, not rounded
    assert config.covered_lateness_steps == 5
    assert config.uncovered_delay_parts == {'wheel_time_constant': 0.05}
    slow = _config(tmp_path, '--plant', 'emulated', '--latency', '0.03', scenario=UNICYCLES)
    assert slow.input_delay_parts['command'] == pytest.approx(0.04)  # 39.5 ms: two ticks
    assert slow.compute_delay_steps == pytest.approx(4.5)


def test_a_robots_file_declares_its_motion_capture_latency_and_response(tmp_path):
    n = load_scenario(UNICYCLES).n_slaves
    robots = tmp_path / 'robots.yaml'
    robots.write_text('robots:\n' + ''.join(
        f'  {i}: {{body: tb_{i}, mocap_latency: {0.01 * (i == 2):g}, response_time: 0.01}}\n'
        for i in range(1, n + 1)))
    config = _config(tmp_path, '--plant', 'robots', '--robots', str(robots), scenario=UNICYCLES)
    assert config.input_delay_parts['motion_capture'] == pytest.approx(0.01)  # the largest
    assert config.input_delay_parts['response'] == pytest.approx(0.01)
    assert config.compute_delay_steps == pytest.approx((0.01 + 0.03 + 0.02 + 0.01) / 0.02)
    robots.write_text('robots:\n' + ''.join(f'  {i}: {{body: tb_{i}, response_time: -1}}\n'
                                            for i in range(1, n + 1)))
    with pytest.raises(Exception, match='response_time: must be a non-negative number'):
        _config(tmp_path, '--plant', 'robots', '--robots', str(robots), scenario=UNICYCLES)


def test_the_run_says_when_it_measured_more_than_was_covered(tmp_path):
    config = _config(tmp_path, '--mode', 'realtime', '--latency', '0.008')  # covers 12 ms
    design = SimpleNamespace(compute_delay_steps=0)
    within = latency_report(config, design, {'latency_p99_ms': 11.9,
                                             'latency_median_ms': 4.0}, None)
    assert within['exceeded'] is False and within['covered_ms'] == pytest.approx(12.0)
    assert within['source'] == 'declared' and within['run_p99_ms'] == 11.9
    beyond = latency_report(config, design, {'latency_p99_ms': 12.1,
                                             'latency_median_ms': 4.0}, None)
    assert beyond['exceeded'] is True
    assert latency_report(_config(tmp_path), design, {}, None) is None  # lockstep


@pytest.mark.parametrize('argv, problem', [
    (('--latency', '0.01'), 'for realtime runs'),
    (('--mode', 'realtime', '--latency', '-1'), 'non-negative'),
    (('--mode', 'realtime', '--calibrate', '2', '--latency', '0.01'), 'give one of them')])
def test_latency_options_that_do_not_go_together(tmp_path, argv, problem):
    with pytest.raises(UsageError, match=problem):
        _config(tmp_path, *argv)

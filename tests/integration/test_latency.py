"""The latency a realtime run's design covers, measured first (--calibrate), recorded with
what the run measured itself (docs/design.md, "Realtime")."""

from __future__ import annotations

import json

import pytest

from swarm_bringup.bag import read_metadata

from .harness import run_experiment

pytestmark = pytest.mark.integration


def test_calibrate_measures_the_layout_then_designs_for_it(tmp_path) -> None:
    out = tmp_path / 'run'
    m = run_experiment(out, '--no-plots', '--mode', 'realtime', '--calibrate', '3',
                       duration=3.0)
    calibration = json.loads((out / 'calibration' / 'metrics.json').read_text())
    measured = calibration['latency']['run_p99_ms']
    assert measured is not None and measured > 0
    latency = m['latency']
    # the (upper) median p99 of this layout's recent runs in this test's own cache: the
    # calibration's alone (to rounding: the cache keeps seconds, metrics milliseconds)
    assert latency['source'] == 'measured' and latency['measured_runs'] == 1
    assert latency['design_p99_ms'] == pytest.approx(measured, rel=1e-12)
    assert latency['covered_ms'] == pytest.approx(1.25 * latency['design_p99_ms'] + 2.0)
    assert m['design_compute_delay_steps'] == 0  # the simulator: the pacer keeps forces in time
    assert latency['run_p99_ms'] == m['latency_p99_ms'] and latency['run_median_ms'] > 0
    assert latency['exceeded'] == (latency['run_p99_ms'] > latency['covered_ms'])
    meta = read_metadata(out / 'run.mcap')['run']
    assert meta['latency_source'] == 'measured'
    assert float(meta['latency_covered_ms']) == pytest.approx(latency['covered_ms'])

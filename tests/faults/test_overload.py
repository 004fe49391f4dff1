"""Overload: 48 slave processes on this machine, in lockstep and in realtime.

Lockstep must hold progress (every step simulated and recorded, missed steps counted);
realtime may not keep 50 Hz here: the world slows down (on_overload slow) rather than let late
forces break links, and says so.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import subprocess

import numpy as np
from swarm_bringup.processes import executable, ros_environment
from swarm_teleop_core.generate import random_tree_scenario
import yaml

from tests.integration.harness import fresh_domain_id

N_SLAVES = 48
DURATION = 1.0


def _run(tmp_path: Path, mode: str) -> tuple[subprocess.CompletedProcess, dict]:
    data = random_tree_scenario(np.random.default_rng(N_SLAVES), N_SLAVES, dim=2,
                                duration=DURATION, push_time=0.5)
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump(data))
    out = tmp_path / mode
    domain = fresh_domain_id()
    done = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
         '--no-plots', '--mode', mode, '--timeout', '900', '--domain-id', str(domain)],
        capture_output=True, text=True, timeout=1200,
        env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stderr[-3000:]
    return done, json.loads((out / 'metrics.json').read_text())


def test_lockstep_holds_progress_with_48_slaves_and_counts_missed_steps(tmp_path: Path) -> None:
    done, m = _run(tmp_path, 'lockstep')
    steps = int(round(DURATION / 0.02))
    assert m['complete'] and m['sim_time'] == DURATION
    assert m['samples'] == steps + 1  # no step skipped, every one recorded
    world = (tmp_path / 'lockstep' / 'logs' / 'world_sim.log').read_text()
    stepped_without = set(re.findall(r'step (\d+) \(t = [^)]*\): no input from', world))
    assert m['missed_steps'] == len(stepped_without)
    assert m['held_ticks'] is None  # a lockstep world waits by design: nothing to hold
    assert m['connectivity_preserved']
    # lockstep trades wall time for exactness: the control rate is what the machine manages
    assert 0 < m['control_rate_median_hz'] and 0 < m['real_time_factor']
    assert 'overloaded' not in done.stderr


def test_realtime_with_48_slaves_slows_down_instead_of_losing_links(tmp_path: Path) -> None:
    """What the product guarantees whatever the load: with ``on_overload slow`` (the default)
    the world lowers its real-time factor while forces come late, so every link is kept and
    every step recorded; each change is logged and in metrics.json."""
    done, m = _run(tmp_path, 'realtime')
    # the start gate and the acknowledged exit: the bag holds every step, even overloaded
    assert m['complete'] and m['sim_time'] == DURATION
    assert m['samples'] == int(round(DURATION / 0.02)) + 1 and m['incomplete_samples'] == 0
    assert m['runtime']['on_overload'] == 'slow'
    assert m['connectivity_preserved'] and m['max_link_distance'] < 1.0
    # the summary line (a realtime run prints its latency line after it)
    summary = [line for line in done.stdout.splitlines() if ', realtime]: ' in line]
    assert summary and 'every link kept' in summary[-1], done.stdout[-2000:]
    rate, nominal = m['control_rate_median_hz'], m['nominal_control_rate_hz']
    assert nominal == 50.0 and 0 < m['control_rate_min_hz'] <= rate
    changes = m['real_time_factor_changes']
    assert ('the world slowed down' in done.stderr) == bool(changes)
    world = (tmp_path / 'realtime' / 'logs' / 'world_sim.log').read_text()
    assert len(re.findall(r'real-time factor [0-9.]+ \((slowed|back up)', world)) >= \
        len(changes)  # the bag may miss none, the log says each
    for change in changes:
        assert 0 < change['to'] <= 1.0 and change['action'] in ('slow', 'recover')
    # the ticks held for a force later than covered: the world's last word, in the bag too
    held = re.findall(r'(\d+) ticks held for a force later than covered\)', world)
    assert held and m['held_ticks'] == int(held[-1]) >= 0, world[-2000:]
    if m['worst_lateness_periods'] > 1:  # beyond the design: it must have slowed down
        assert changes and changes[0]['action'] == 'slow'

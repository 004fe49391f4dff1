"""Realtime mode against N: the control rate the slaves achieve and whether the links hold.

Each N runs the real system in realtime mode (world_sim on its own 50 Hz wall timer, slaves on
theirs) on a random planar tree for 2 s of sim time. On this 2-core machine the processes
cannot keep up beyond a few slaves; the table says how far below 50 Hz they fall and what that
does to the links (lockstep keeps them at every N: see bench_lockstep.py).
Run: source install/setup.bash && .venv/bin/python bench/bench_overload.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import tempfile

import _common  # noqa: F401  (import paths)
from _common import markdown, save
import numpy as np
from swarm_bringup.processes import executable, ros_environment
from swarm_teleop_core.generate import random_tree_scenario
import yaml

SIZES = (6, 12, 24, 48)
DURATION = 2.0


def main() -> None:
    rows = []
    for n in SIZES:
        with tempfile.TemporaryDirectory() as tmp:
            data = random_tree_scenario(np.random.default_rng(n), n, dim=2, duration=DURATION,
                                        push_time=1.0)
            scenario = Path(tmp) / 'scenario.yaml'
            scenario.write_text(yaml.safe_dump(data))
            out = Path(tmp) / 'out'
            domain = 1 + (os.getpid() + n) % 100
            done = subprocess.run(
                [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
                 str(out), '--no-plots', '--mode', 'realtime', '--timeout', '1500',
                 '--domain-id', str(domain)],
                capture_output=True, text=True, env=ros_environment(domain), timeout=1800)
            if done.returncode != 0:
                raise SystemExit(f'N={n}: run failed:\n{done.stderr[-2000:]}')
            m = json.loads((out / 'metrics.json').read_text())
        rows.append({'N': n, 'control_rate_median_hz': m['control_rate_median_hz'],
                     'control_rate_min_hz': m['control_rate_min_hz'],
                     'real_time_factor': m['real_time_factor'],
                     'latency_median_ms': m['latency_median_ms'],
                     'latency_p99_ms': m['latency_p99_ms'],
                     'links_kept': m['connectivity_preserved'],
                     'max_link': m['max_link_distance'], 'run_wall_time_s': m['wall_time']})
        print(rows[-1], flush=True)
    table = markdown(
        ['N', 'control rate, median [Hz]', 'slowest slave [Hz]', 'of nominal 50 Hz',
         'real-time factor', 'pose->force latency median / p99 [ms]', 'links kept',
         'max link [m]'],
        [(r['N'], r['control_rate_median_hz'], r['control_rate_min_hz'],
          f"{r['control_rate_median_hz'] / 50:.0%}", r['real_time_factor'],
          f"{r['latency_median_ms']:.4g} / {r['latency_p99_ms']:.4g}", r['links_kept'],
          r['max_link']) for r in rows])
    save('overload', rows, table,
         'source install/setup.bash && .venv/bin/python bench/bench_overload.py')


if __name__ == '__main__':
    main()

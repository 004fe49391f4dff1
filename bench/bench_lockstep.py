"""Lockstep scaling: wall time per control step and real-time factor against N.

Each N runs the real system (world_sim, N slave processes, master bridge, recorder) through
the experiment runner on a random planar tree, 4 s of sim time at h = 20 ms; the per-step
wall time is the slope of the world's status messages' receive times over the steps.
Run: source install/setup.bash && .venv/bin/python bench/bench_lockstep.py
"""

from __future__ import annotations

from pathlib import Path
import tempfile

from _common import experiment, markdown, save, write_random_scenario
import numpy as np
from swarm_bringup.bag import read_messages
from swarm_teleop_core import topics

SIZES = (6, 12, 24, 48)
DURATION = 4.0


def step_wall_time(bag: Path) -> tuple[float, int]:
    steps, times = [], []
    for _topic, _type, log_time, msg in read_messages(bag, {topics.WORLD_STATUS}):
        steps.append(msg.data[0])
        times.append(log_time / 1e9)
    steps, times = np.array(steps), np.array(times)
    keep = steps >= 1  # step 0 waits for every process to start
    slope = np.polyfit(steps[keep], times[keep], 1)[0]
    return float(slope), int(steps.max())


def main() -> None:
    rows = []
    for n in SIZES:
        with tempfile.TemporaryDirectory() as tmp:
            scenario = write_random_scenario(tmp, n, n, duration=DURATION, push_time=2.0)
            with experiment(scenario) as (metrics, out):
                per_step, steps = step_wall_time(out / 'run.mcap')
        rows.append({'N': n, 'steps': steps, 'wall_per_step_ms': 1e3 * per_step,
                     'real_time_factor': 0.02 / per_step,
                     'missed_steps': metrics['missed_steps'],
                     'links_kept': metrics['connectivity_preserved'],
                     'run_wall_time_s': metrics['wall_time']})
        print(rows[-1], flush=True)
    base = rows[0]['wall_per_step_ms']
    table = markdown(
        ['N', 'wall per step [ms]', 'ratio to N = 6', 'real-time factor', 'missed steps',
         'links kept', 'run wall time incl. start-up [s]'],
        [(r['N'], r['wall_per_step_ms'], r['wall_per_step_ms'] / base, r['real_time_factor'],
          r['missed_steps'], r['links_kept'], r['run_wall_time_s']) for r in rows])
    save('lockstep', rows, table,
         'source install/setup.bash && .venv/bin/python bench/bench_lockstep.py')


if __name__ == '__main__':
    main()

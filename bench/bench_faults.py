"""Lossy and delayed relays: links kept and smallest margin against drop rate and delay.

The default scenario through the real system (lockstep), world_sim dropping each relayed pose
with a probability (seeded) or delivering it some control periods late.
Run: source install/setup.bash && .venv/bin/python bench/bench_faults.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import tempfile

import _common
from _common import markdown, save
from swarm_bringup.processes import executable, ros_environment

CASES = [(0.0, 0), (0.1, 0), (0.3, 0), (0.5, 0), (0.0, 1), (0.0, 2), (0.0, 3), (0.0, 5)]


def main() -> None:
    scenario = _common.ROOT / 'config' / 'scenarios' / 'default.yaml'
    rows = []
    for drop, delay in CASES:
        domain = 1 + (os.getpid() + len(rows)) % 100
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / 'out'
            done = subprocess.run(
                [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
                 str(out), '--no-plots', '--relay-drop', str(drop), '--relay-delay', str(delay),
                 '--domain-id', str(domain)], capture_output=True, text=True,
                env=ros_environment(domain), timeout=1800)
            if done.returncode != 0:
                raise SystemExit(f'drop {drop} delay {delay}: {done.stderr[-2000:]}')
            m = json.loads((out / 'metrics.json').read_text())
        rows.append({'drop': drop, 'delay_steps': delay, 'links_kept': m['connectivity_preserved'],
                     'min_margin': m['min_margin'], 'max_link': m['max_link_distance'],
                     'moved_along_f': m['centroid_displacement_along_f'],
                     'sync_error_final': m['sync_error_final'],
                     'relays_dropped': m['relays_dropped'], 'wall_time': m['wall_time']})
        print(rows[-1], flush=True)
    table = markdown(
        ['drop rate', 'delay [periods]', 'links kept', 'smallest margin [m]', 'moved along f [m]',
         'final sync error [m]', 'relays dropped', 'wall time [s]'],
        [(r['drop'], r['delay_steps'], r['links_kept'], r['min_margin'], r['moved_along_f'],
          r['sync_error_final'], r['relays_dropped'], r['wall_time']) for r in rows])
    save('faults', rows, table,
         'source install/setup.bash && .venv/bin/python bench/bench_faults.py')


if __name__ == '__main__':
    main()

"""Lossy and delayed relays: links kept and smallest margin against drop rate and delay.

The default scenario and a suite of random trees, through the real system (lockstep),
world_sim dropping each relayed pose with a probability (seeded) or delivering it some control
periods late.
Run: source install/setup.bash && .venv/bin/python bench/bench_faults.py
"""

from __future__ import annotations

from pathlib import Path
import tempfile

import _common
from _common import experiment, markdown, save, write_random_scenario
import numpy as np

CASES = [(0.0, 0), (0.1, 0), (0.3, 0), (0.5, 0), (0.0, 1), (0.0, 2), (0.0, 3), (0.0, 4), (0.0, 5)]
SUITE_SIZES = (6, 10, 14)  # random planar trees, 10 s each (push 5 s, release 5 s)


def run_case(scenario: Path, drop: float, delay: int, tag: str) -> dict:
    with experiment(scenario, '--relay-drop', str(drop), '--relay-delay', str(delay)) as (m, _):
        pass
    row = {'scenario': tag, 'drop': drop, 'delay_steps': delay,
           'links_kept': m['connectivity_preserved'], 'min_margin': m['min_margin'],
           'max_link': m['max_link_distance'],
           'moved_along_f': m['centroid_displacement_along_f'],
           'sync_error_final': m['sync_error_final'], 'relays_dropped': m['relays_dropped'],
           'wall_time': m['wall_time']}
    print(row, flush=True)
    return row


def suite_table(rows: list[dict]) -> str:
    """Per fault case over the random suite: links kept, worst margin, mean displacement."""
    lines = []
    for drop, delay in CASES:
        case = [r for r in rows if r['drop'] == drop and r['delay_steps'] == delay]
        lines.append((drop, delay, f"{sum(r['links_kept'] for r in case)}/{len(case)}",
                      min(r['min_margin'] for r in case),
                      float(np.mean([r['moved_along_f'] for r in case])),
                      max(r['sync_error_final'] for r in case),
                      float(np.mean([r['wall_time'] for r in case]))))
    return markdown(['drop rate', 'delay [periods]', 'runs with every link kept',
                     'smallest margin [m]', 'mean moved along f [m]',
                     'worst final sync error [m]', 'mean wall time [s]'], lines)


def main() -> None:
    default = _common.ROOT / 'config' / 'scenarios' / 'default.yaml'
    rows = [run_case(default, drop, delay, 'default') for drop, delay in CASES]
    suite = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in SUITE_SIZES:
            path = write_random_scenario(tmp, n, 100 + n, duration=10.0, push_time=5.0)
            suite += [run_case(path, drop, delay, f'random N={n}') for drop, delay in CASES]
    table = markdown(
        ['drop rate', 'delay [periods]', 'links kept', 'smallest margin [m]', 'moved along f [m]',
         'final sync error [m]', 'relays dropped', 'wall time [s]'],
        [(r['drop'], r['delay_steps'], r['links_kept'], r['min_margin'], r['moved_along_f'],
          r['sync_error_final'], r['relays_dropped'], r['wall_time']) for r in rows])
    table = (f'Default scenario (30 s):\n\n{table}\n\nRandom planar trees, N = '
             f'{", ".join(map(str, SUITE_SIZES))} (10 s each, seeds 100 + N):\n\n'
             + suite_table(suite))
    save('faults', rows + suite, table,
         'source install/setup.bash && .venv/bin/python bench/bench_faults.py')


if __name__ == '__main__':
    main()

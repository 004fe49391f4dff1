"""Realtime mode against N: the control rate the slaves achieve and whether the links hold.

Each N runs the real system in realtime mode (world_sim on its own 50 Hz wall timer, slaves on
theirs) on a random planar tree for 2 s of sim time. On this 2-core machine the processes
cannot keep up beyond a few slaves; the table says how far below 50 Hz they fall and what that
does to the links (lockstep keeps them at every N: see bench_lockstep.py).
Run: source install/setup.bash && .venv/bin/python bench/bench_overload.py
"""

from __future__ import annotations

import tempfile

from _common import experiment, markdown, save, write_random_scenario

SIZES = (6, 12, 24, 48)
DURATION = 2.0


def main() -> None:
    rows = []
    for n in SIZES:
        with tempfile.TemporaryDirectory() as tmp:
            scenario = write_random_scenario(tmp, n, n, duration=DURATION, push_time=1.0)
            with experiment(scenario, '--mode', 'realtime', '--timeout', '1500') as (m, _):
                pass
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

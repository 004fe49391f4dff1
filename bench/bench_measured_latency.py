"""The latency a realtime design covers, assumed (the constant measured once at N = 24) against
measured (this host, this layout), and a plant's input delay as a fraction of periods
against whole periods; both sides of each comparison in one run. In the simulator the
measured figure does not change the design (the pacer keeps the forces in time: compute
delay 0); it gives the real-time factor to expect. On a plant it is part of the input delay.

Through the system, for N = 6 (default) and N = 24 (a random planar tree, seed 0): two
realtime runs of `experiment` in a fresh latency cache: the first designs for the constant
(nothing measured yet) and records what it measured, the second designs for that figure
with the margin (``validation.covered_latency``). Per run: where the figure came from, what
the design covered, its compute delay, its offline follow speed, and what the run measured
(pose -> force p99 and median), its follow speed and links.

Offline, the emulated unicycles (``config/scenarios/unicycles.yaml``): the design's follow
speed at the input delay of before (2 whole periods), at today's fractional delay of the
emulated path (3.5 periods: motion capture 20 ms, a frame and a bridge period of sampling,
the command at the next bridge tick) and at that delay rounded up to whole periods (4).
Per run also the ticks the world held rather than apply a force later than covered
(``held_ticks``) and the smallest margin r - longest tree link.

Run: source install/setup.bash && .venv/bin/python bench/bench_measured_latency.py
[--sizes 6,24] [--measured-runs K] [--no-offline] [--name NAME] (K runs designed for the
measured figure after the first, each in turn; --no-offline leaves the unicycles table out).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

import _common  # noqa: F401  (import paths)
from _common import experiment, markdown, ROOT, save, write_random_scenario

DURATION = '8'
DOMAIN = os.environ.get('ROS_DOMAIN_ID', '40')  # this session's domain, not one from the pid


def through_the_system(directory: Path, sizes: list[int], measured_runs: int) -> list[dict]:
    rows = []
    scenarios = {n: ROOT / 'config' / 'scenarios' / 'default.yaml' if n == 6 else
                 write_random_scenario(directory, n, 0) for n in sizes}
    for n, scenario in scenarios.items():
        attempts = ['first run (nothing measured)'] + [
            f'run {k + 2} (measured by the runs before)' for k in range(measured_runs)]
        for attempt in attempts:
            with experiment(scenario, '--mode', 'realtime', '--duration', DURATION,
                            '--domain-id', DOMAIN) as (m, _):
                latency = m['latency']
                rows.append({
                    'n': n, 'run': attempt, 'source': latency['source'],
                    'design_p99_ms': latency['design_p99_ms'],
                    'covered_ms': latency['covered_ms'],
                    'compute_delay': m['design_compute_delay_steps'],
                    'design_follow_speed': m['design_follow_speed'],
                    'run_p99_ms': latency['run_p99_ms'],
                    'run_median_ms': latency['run_median_ms'],
                    'exceeded': latency['exceeded'], 'follow_speed': m['follow_speed'],
                    'links_kept': m['connectivity_preserved'],
                    'expected_rtf': latency['expected_real_time_factor'],
                    'late_steps': m['late_steps'], 'rtf_changes':
                        len(m.get('real_time_factor_changes') or []),
                    'held_ticks': m.get('held_ticks'),
                    'smallest_margin': m.get('min_margin'),
                    'load_1min': round(os.getloadavg()[0], 1)})
            print(rows[-1], flush=True)
    return rows


def offline(measured_p99_ms: float | None) -> list[dict]:
    """The unicycles design at the input delays of before, now (the constant), rounded up,
    and now with the pose -> force p99 the N = 6 runs measured."""
    import math
    from swarm_teleop_core.autodesign import make_design
    from swarm_teleop_core.scenario import load_scenario
    from swarm_teleop_core.validation import covered_latency, Lateness
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'unicycles.yaml')
    h = s.period
    cases = [('2 whole periods (before)', 2.0),
             ('3.5 periods, fractional (now, 18.6 ms assumed)', 3.5),
             ('3.5 rounded up to 4 periods', 4.0)]
    if measured_p99_ms is not None:
        covered = covered_latency(measured_p99_ms / 1e3)
        delay = (0.02 + 0.01 + h + h * max(1, math.ceil(covered / h - 1e-9))) / h
        cases.append((f'{delay:g} periods, fractional (now, {measured_p99_ms:.1f} ms '
                      'measured at N = 6)', delay))
    rows = []
    for label, delay in cases:
        started = time.perf_counter()
        d = make_design(s, compute_delay=delay, lateness=Lateness())
        rows.append({'scenario': 'unicycles', 'input_delay': label, 'periods': delay,
                     'feasible': d.feasible,
                     'follow_speed': (d.following or {}).get('follow_speed'),
                     'design_seconds': time.perf_counter() - started})
        print(rows[-1], flush=True)
    return rows


def _offline_table(plant: list[dict]) -> str:
    return markdown(['scenario', 'input delay designed for', 'feasible', 'follow speed [m/s]',
                     'design [s]'],
                    [[r['scenario'], r['input_delay'], r['feasible'], r['follow_speed'],
                      r['design_seconds']] for r in plant])


def tables(rows: list[dict]) -> str:
    system = [r for r in rows if 'n' in r]
    plant = [r for r in rows if 'n' not in r]
    return (markdown(['N', 'run', 'figure', 'its p99 [ms]', 'covered [ms]', 'compute delay',
                      'design follow [m/s]', 'run p99 [ms]', 'run median [ms]', 'exceeded',
                      'run follow [m/s]', 'links kept', 'smallest margin [m]',
                      'expected RTF', 'late steps', 'RTF changes', 'held ticks',
                      'load (1 min)'],
                     [[r['n'], r['run'], r['source'], r['design_p99_ms'], r['covered_ms'],
                       r['compute_delay'], r['design_follow_speed'], r['run_p99_ms'],
                       r['run_median_ms'], r['exceeded'], r['follow_speed'], r['links_kept'],
                       r.get('smallest_margin', '-'), r['expected_rtf'], r['late_steps'],
                       r['rtf_changes'], r.get('held_ticks', '-'), r.get('load_1min', '-')]
                      for r in system])
            + ('\n\n' + _offline_table(plant) if plant else '')
            + '\n\nOne run on this 2-core machine: the latencies and design times are its own '
            'under the load shown (the 1-minute load average at the end of each run; the runs '
            'before this column was added: loaded, shared with other sessions).')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sizes', default='6,24', help='N of the runs (comma separated)')
    parser.add_argument('--measured-runs', type=int, default=1,
                        help='runs designed for the measured figure, after the first')
    parser.add_argument('--no-offline', action='store_true',
                        help='leave out the offline unicycles designs')
    parser.add_argument('--name', default='measured_latency',
                        help='results file name in bench/results (default: %(default)s)')
    args = parser.parse_args()
    try:
        sizes = [int(w) for w in args.sizes.split(',')]
    except ValueError:
        parser.error(f'--sizes {args.sizes!r}: not a comma-separated list of integers')
    if args.measured_runs < 0 or any(n < 2 for n in sizes):
        parser.error('--measured-runs must be >= 0 and every size >= 2')
    with tempfile.TemporaryDirectory() as tmp:
        os.environ['XDG_CACHE_HOME'] = str(Path(tmp) / 'cache')  # a fresh latency cache
        system = through_the_system(Path(tmp), sizes, args.measured_runs)
        measured = [r['run_p99_ms'] for r in system if r['n'] == 6 and r['run_p99_ms']]
        rows = system + ([] if args.no_offline else
                         offline(max(measured) if measured else None))
    save(args.name, rows, tables(rows),
         'source install/setup.bash && .venv/bin/python bench/bench_measured_latency.py '
         + ' '.join(sys.argv[1:]))
    return 0


if __name__ == '__main__':
    _common.main_or_tables('measured_latency', tables, main)

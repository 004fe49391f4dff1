"""Realtime following: the realtime design of 0d95bb9..78d5746 (a sustained compute delay of
one period) against today's (the compute delay the measured latency gives, 0 at h = 20 ms,
plus intermittent lateness: ``validation.realtime_timing``), and the lockstep design, in one
run.

Offline (sampled runs, point masses, exact ZOH), per shipped scenario: each design's follow
speed (docs/design.md, "Following") on time, with a sustained compute delay of 1, and under
the lateness patterns of ``validation.Lateness`` (the f_bar push along the scenario's push);
design time. Through the system: the default scenario, 30 s, lockstep and realtime runs of
`experiment` (today's designs), follow speed and displacement along f measured on the run,
with the lateness the world saw (late steps, worst lateness).
Run: source install/setup.bash && .venv/bin/python bench/bench_realtime_follow.py
"""

from __future__ import annotations

import math
import time

import _common  # noqa: F401  (import paths)
from _common import experiment, markdown, ROOT, save
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.following import follow_speed
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.simulate import simulate
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.following import push_direction_of
from swarm_teleop_core.validation import Lateness, realtime_timing

SCENARIOS = ('default', 'random_tree_14', 'eight_hosts')


def _late_speed(scenario, design, mask) -> float:
    """Follow speed of the f_bar push (8 s) with forces late where ``mask`` says."""
    h = design.period
    unit = push_direction_of(scenario)
    run = simulate(scenario, swarm_controller('tree_connectivity', design, scenario.tree,
                                              scenario.positions),
                   period=h, duration=8.0, profile=lambda t: scenario.f_bar * unit,
                   stop_distance=scenario.radius, late=mask)
    if run.diverged or run.t[-1] < 8.0 - 0.5 * h:
        return math.nan
    c = run.x.mean(axis=1) @ unit
    half = len(c) // 2
    return float((c[-1] - c[half]) / (run.t[-1] - run.t[half]))


def offline(name: str) -> list[dict]:
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
    compute_delay, lateness = realtime_timing(s.period)
    masks = Lateness().masks(int(round(8.0 / s.period)), s.n_slaves, s.period)
    rows = []
    for label, kwargs in (('lockstep', {}), ('realtime, compute delay 1 (before)',
                                             {'compute_delay': 1}),
                          ('realtime, measured timing (now)',
                           {'compute_delay': compute_delay, 'lateness': lateness})):
        started = time.perf_counter()
        d = make_design(s, **kwargs)
        row = {'scenario': name, 'design': label, 'design_seconds': time.perf_counter() - started,
               'on_time': follow_speed(s, d, compute_delay=0)['follow_speed'],
               'compute_delay_1': follow_speed(s, d, compute_delay=1)['follow_speed']}
        for pattern, mask in masks.items():
            row[pattern] = _late_speed(s, d, mask)
        rows.append(row)
        print(row, flush=True)
    return rows


def system() -> list[dict]:
    rows = []
    for mode in ('lockstep', 'realtime'):
        with experiment(ROOT / 'config' / 'scenarios' / 'default.yaml', '--mode', mode) as \
                (m, _):
            rows.append({'mode': mode, 'follow_speed': m['follow_speed'],
                         'design_follow_speed': m['design_follow_speed'],
                         'displacement': m['centroid_displacement_along_f'],
                         'links_kept': m['connectivity_preserved'],
                         'late_steps': m['late_steps'], 'steps': m['samples'],
                         'worst_lateness': m['worst_lateness_periods'],
                         'latency_p99_ms': m.get('latency_p99_ms', math.nan)})
        print(rows[-1], flush=True)
    return rows


def tables(rows: list[dict]) -> str:
    off = [r for r in rows if 'design' in r]
    patterns = [k for k in off[0] if k.endswith('late') or 'late for' in k or 'late,' in k]
    t1 = markdown(['scenario', 'design', 'design [s]', 'follow on time [m/s]',
                   'every force 1 period late'] + patterns,
                  [[r['scenario'], r['design'], r['design_seconds'], r['on_time'],
                    r['compute_delay_1']] + [r[p] for p in patterns] for r in off])
    sysrows = [r for r in rows if 'mode' in r]
    t2 = markdown(['mode', 'follow speed [m/s]', 'design follow speed [m/s]',
                   'displacement along f [m]', 'links kept', 'late steps / steps',
                   'worst lateness [periods]', 'latency p99 [ms]'],
                  [[r['mode'], r['follow_speed'], r['design_follow_speed'], r['displacement'],
                    r['links_kept'], f"{r['late_steps']} / {r['steps']}", r['worst_lateness'],
                    r['latency_p99_ms']] for r in sysrows])
    lock = next(r for r in sysrows if r['mode'] == 'lockstep')['follow_speed']
    real = next(r for r in sysrows if r['mode'] == 'realtime')['follow_speed']
    return (f'Offline, follow speed [m/s] (NaN: a link was lost):\n\n{t1}\n\n'
            f'Through the system (default, 30 s):\n\n{t2}\n\n'
            f'realtime / lockstep follow speed through the system: {real / lock:.2f}')


def main() -> int:
    rows = [row for name in SCENARIOS for row in offline(name)] + system()
    save('realtime_follow', rows, tables(rows),
         'source install/setup.bash && .venv/bin/python bench/bench_realtime_follow.py')
    return 0


if __name__ == '__main__':
    _common.main_or_tables('realtime_follow', tables, main)

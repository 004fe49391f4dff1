"""Late relays and the corrected K_1, on a random suite (offline, point masses, exact ZOH).

1. Longest relay delay (in control periods, up to MAX_DELAY) at which every link is kept:
   the delay-blind auto design (made for 0) run at each delay, against the delay-aware design
   (the longest D for which `design --relay-delay D` finds a design that keeps every link at D).
2. What the K_1 correction of (22) costs: centroid displacement along f of the auto design with
   (22) as printed against the corrected one (same search, same validation run).
Run: .venv/bin/python bench/bench_delay.py
"""

from __future__ import annotations

import time

import _common  # noqa: F401  (import paths)
from _common import markdown, save
import numpy as np
from swarm_teleop_core.autodesign import AutoOptions, make_design, validate
from swarm_teleop_core.generate import random_tree_scenario
from swarm_teleop_core.scenario import parse_scenario

SIZES = (6, 8, 10, 12, 14, 16, 18, 20)
MAX_DELAY = 10


def longest_kept(scenario, design) -> int:
    """Largest delay in 0..MAX_DELAY at which the design keeps every link (-1: none)."""
    kept = -1
    for delay in range(MAX_DELAY + 1):
        if not validate(scenario, design, scenario.period, relay_delay=delay)['links_kept']:
            break
        kept = delay
    return kept


def longest_designed(scenario) -> tuple[int, float]:
    """Largest D <= MAX_DELAY with a validated delay-aware design (bisection), and its
    displacement along f at D."""
    def attempt(delay):
        d = make_design(scenario.with_relay_delay(delay))
        ok = d.feasible and bool(d.validation and d.validation['links_kept'])
        return ok, d
    lo, hi, best = 0, MAX_DELAY, None
    ok, d = attempt(0)
    if not ok:
        return -1, float('nan')
    best = d
    while lo < hi:
        mid = (lo + hi + 1) // 2
        ok, d = attempt(mid)
        if ok:
            lo, best = mid, d
        else:
            hi = mid - 1
    return lo, best.validation['centroid_displacement_along_f']


def main() -> None:
    rows = []
    for n in SIZES:
        scenario = parse_scenario(random_tree_scenario(np.random.default_rng(100 + n), n, dim=2,
                                                       duration=10.0, push_time=5.0))
        started = time.monotonic()
        blind = make_design(scenario)
        printed = make_design(scenario, options=AutoOptions(gain_form='printed'))
        aware_delay, aware_moved = longest_designed(scenario)
        row = {'n': n, 'seed': 100 + n,
               'blind_longest_delay_kept': longest_kept(scenario, blind) if blind.feasible
               else None,
               'aware_longest_delay_met': aware_delay, 'aware_moved_at_that_delay': aware_moved,
               'moved_corrected': blind.validation['centroid_displacement_along_f']
               if blind.feasible else None,
               'moved_printed': printed.validation['centroid_displacement_along_f']
               if printed.feasible else None,
               'K1_corrected': float(blind.K0[0]) if blind.feasible else None,
               'K1_printed': float(printed.K0[0]) if printed.feasible else None,
               'seconds': time.monotonic() - started}
        print(row, flush=True)
        rows.append(row)
    table = markdown(
        ['N', f'delay-blind: longest delay kept (of {MAX_DELAY})',
         f'delay-aware: longest delay met (of {MAX_DELAY})', 'moved along f at it [m]',
         'moved, corrected K_1 [m]', 'moved, printed K_1 [m]', 'K_1(0) corrected',
         'K_1(0) printed'],
        [(r['n'], r['blind_longest_delay_kept'], r['aware_longest_delay_met'],
          r['aware_moved_at_that_delay'], r['moved_corrected'], r['moved_printed'],
          r['K1_corrected'], r['K1_printed']) for r in rows])
    save('delay', rows, f'Random planar trees (seeds 100 + N, 10 s: push 5 s at f_bar, release '
         f'5 s), h = 20 ms, offline sampled runs:\n\n{table}',
         '.venv/bin/python bench/bench_delay.py')


if __name__ == '__main__':
    main()

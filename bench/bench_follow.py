"""Following: the auto design of 0d95bb9 (fixed samples ranked by a proxy) against the
following optimiser, on the shipped scenarios, in one run; and the trade-off figures.

Table 1, per shipped scenario with ``design: auto`` and per strategy (``ranking`` = 0d95bb9's
search, reimplemented behind ``AutoOptions(strategy='ranking')``; ``optimise`` = today's):
design time, follow speed (README "Following"; along the scenario's push and, as in issue 21,
along x), guaranteed margin psi_max - V_p(0) - Delta, certified (Theorem 1 feasible) and
validated; the delay-free design run with relays 4 periods late; the `--relay-delay 4` design at
4 (and whether it keeps every link under the nine validation profiles at 4, 6 and 8); the
realtime design (compute delay 1: what realtime designs assumed until 78d5746).

Figures (bench/results/follow_tradeoff.png): follow speed of the optimised design against the
relay delay it is designed for (0..8 periods), and follow speed against the guaranteed margin
over every candidate the optimiser evaluated that meets Theorem 1 and the predictor.
Run: .venv/bin/python bench/bench_follow.py
"""

from __future__ import annotations

import math
import time

import _common  # noqa: F401  (import paths)
from _common import markdown, RESULTS, ROOT, save
import numpy as np
from swarm_teleop_core import autodesign
from swarm_teleop_core.autodesign import AutoOptions, make_design
from swarm_teleop_core.following import follow_speed
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.validation import validate_profiles

SCENARIOS = ('default', 'random_tree_14', 'eight_hosts', 'baseline_push')
DELAYS = (0, 1, 2, 4, 6, 8)
SETTLE_TIMES = (2.0, 3.0, 5.0, 10.0)


def _speed(scenario, design, **kwargs) -> float:
    if not design.feasible:
        return math.nan
    return follow_speed(scenario, design, **kwargs)['follow_speed']


def _margin(design) -> float:
    return design.psi_max - design.Vp0 - design.Delta if design.feasible else math.nan


def compare(name: str) -> list[dict]:
    """Both strategies on one shipped scenario."""
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
    x_axis = np.eye(s.dim)[0]
    rows = []
    for strategy in ('ranking', 'optimise'):
        opts = AutoOptions(strategy=strategy)
        started = time.perf_counter()
        d = make_design(s, options=opts)
        seconds = time.perf_counter() - started
        late = make_design(s.with_relay_delay(4), options=opts)
        profiles = validate_profiles(s, late, s.period, 4) if late.feasible else None
        realtime = make_design(s, options=opts, compute_delay=1)
        row = {'scenario': name, 'strategy': strategy, 'design_seconds': seconds,
               'certified': d.feasible, 'validated': bool(d.validation and
                                                          d.validation['links_kept']),
               'follow_speed': _speed(s, d), 'follow_speed_x': _speed(s, d, direction=x_axis),
               'guaranteed_margin': _margin(d),
               'blind_at_4': _speed(s, d, relay_delay=4),
               'aware_at_4': _speed(s, late, relay_delay=4),
               'aware_profiles_kept': None if profiles is None else profiles['links_kept'],
               'realtime': _speed(s, realtime, compute_delay=1),
               'params': {k: float(getattr(d, k)) for k in ('rho', 'sigma', 'Gamma')}
               | {'B_1': float(d.B[0]), 'K_1(0)': float(d.K0[0])} if d.feasible else None}
        print(row, flush=True)
        rows.append(row)
    return rows


def delay_budget(name: str) -> list[tuple[int, float]]:
    """Follow speed at D of the design for relays D periods late."""
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
    out = []
    for delay in DELAYS:
        d = make_design(s.with_relay_delay(delay))
        out.append((delay, _speed(s, d, relay_delay=delay)))
        print(name, 'delay', delay, out[-1][1], flush=True)
    return out


def margin_front(name: str) -> list[tuple[float, float]]:
    """(guaranteed margin, steady follow speed) of every candidate the optimiser evaluated
    that meets Theorem 1 and the predictor."""
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
    seen = {}
    original = autodesign.optimise

    def spy(evaluator, starts, limits, *args, **kwargs):
        seen['evaluator'], seen['limits'] = evaluator, limits
        return original(evaluator, starts, limits, *args, **kwargs)
    autodesign.optimise = spy
    try:
        make_design(s)
    finally:
        autodesign.optimise = original
    return [(_margin(item.design), item.speed) for item in seen['evaluator'].evaluated
            if item.meets(seen['limits'])]


def settle_sweep(name: str) -> list[dict]:
    """What the settle requirement costs: the design for several settle times, its follow
    speed and how still the swarm is at the end of the scenario (offline run)."""
    from swarm_teleop_core.controllers import swarm_controller
    from swarm_teleop_core.metrics import link_report
    from swarm_teleop_core.simulate import simulate
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
    out = []
    for settle in SETTLE_TIMES:
        d = make_design(s, options=AutoOptions(settle_time=settle))
        row = {'scenario': name, 'settle_time': settle, 'follow_speed': _speed(s, d)}
        if d.feasible:
            run = simulate(s, swarm_controller('tree_connectivity', d, s.tree, s.positions))
            row['sync_error_final'] = link_report(run.x, s.tree, s.radius)['sync_error_final']
            row['speed_final_max'] = float(np.linalg.norm(run.v[-1], axis=1).max())
        print(row, flush=True)
        out.append(row)
    return out


def figure(budgets: dict, fronts: dict) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, points in budgets.items():
        a.plot([p[0] for p in points], [p[1] for p in points], 'o-', label=name)
    a.set_xlabel('relay delay designed for and run at [periods of 20 ms]')
    a.set_ylabel('follow speed [m/s]')
    a.set_yscale('log')
    a.set_title('follow speed against the delay budget')
    a.legend()
    for name, points in fronts.items():
        b.scatter([p[0] for p in points], [p[1] for p in points], s=8, label=name)
    b.set_xscale('log')
    b.set_yscale('log')
    b.set_xlabel('guaranteed margin psi_max - V_p(0) - Delta [J]')
    b.set_ylabel('steady follow speed [m/s]')
    b.set_title('candidates meeting Theorem 1 and the predictor')
    b.legend()
    fig.tight_layout()
    fig.savefig(RESULTS / 'follow_tradeoff.png', dpi=110)


def main() -> None:
    rows = []
    for name in SCENARIOS:
        rows += compare(name)
    table = markdown(
        ['scenario', 'search', 'design [s]', 'certified', 'validated', 'follow [m/s]',
         'follow along x [m/s]', 'margin psi_max - V_p(0) - Delta', 'delay-free design, 4 late',
         '--relay-delay 4 design, 4 late', 'it keeps the 9 profiles at 4, 6, 8',
         'realtime design (compute delay 1)'],
        [(r['scenario'], r['strategy'], r['design_seconds'], r['certified'], r['validated'],
          r['follow_speed'], r['follow_speed_x'], r['guaranteed_margin'], r['blind_at_4'],
          r['aware_at_4'], r['aware_profiles_kept'], r['realtime']) for r in rows])
    budgets = {name: delay_budget(name) for name in ('default', 'random_tree_14')}
    fronts = {name: margin_front(name) for name in ('default', 'random_tree_14')}
    figure(budgets, fronts)
    settles = settle_sweep('default') + settle_sweep('random_tree_14')
    settle_table = markdown(
        ['scenario', 'settle time [s]', 'follow [m/s]', 'final sync error [m]',
         'final speed [m/s]'],
        [(r['scenario'], r['settle_time'], r['follow_speed'], r.get('sync_error_final'),
          r.get('speed_final_max')) for r in settles])
    budget_table = markdown(['scenario'] + [f'D = {d}' for d in DELAYS],
                            [[name] + [p[1] for p in points] for name, points in budgets.items()])
    save('follow', {'rows': rows, 'delay_budget': budgets, 'settle': settles,
                    'margin_front': {k: v for k, v in fronts.items()}},
         f'Shipped scenarios, h = 20 ms, offline sampled runs (point masses, exact ZOH); follow '
         f'speed in m/s (NaN: a link was lost):\n\n{table}\n\nFollow speed of the optimised '
         f'`--relay-delay D` design, run at D:\n\n{budget_table}\n\nThe settle requirement '
         f'(slowest mode at the travelling state, default: a quarter of the time left after '
         f'the push, at least 2 s) against following, end of the scenario\'s run:'
         f'\n\n{settle_table}\n\nFigure: follow_tradeoff.png',
         '.venv/bin/python bench/bench_follow.py')


if __name__ == '__main__':
    main()

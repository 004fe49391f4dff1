"""Longest control period that keeps every link: auto design against fixed heuristic picks.

Default scenario, physics step 0.1 ms, offline sampled runs (exact ZOH) of the full 30 s
profile. For ``auto`` the design is redone for each period (what ``design --period H`` does);
the picks of shared/notes/gain_stiffness.md keep their gains at every period.
Run: .venv/bin/python bench/bench_period.py
"""

from __future__ import annotations

import _common
from _common import markdown, save
from swarm_teleop_core.autodesign import auto_design
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.metrics import link_report
from swarm_teleop_core.scenario import load_scenario, Scenario
from swarm_teleop_core.simulate import simulate

PERIODS = (0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5)
PICKS = {
    'naive (note row 1)': {'rho': 1, 'sigma': 0.1, 'eta': 1, 'gamma': 1, 'zeta': 1,
                           'Gamma': 10, 'B': 10, 'q_fraction': 0.1},
    'stiffness-aware (note row 3)': {'rho': 0.03, 'sigma': 1, 'eta': 0.3, 'gamma': 0.3,
                                     'zeta': 0.3, 'Gamma': 1000, 'B': 30, 'q_fraction': 0.3},
}


def keeps_links(scenario: Scenario, design, period: float) -> bool:
    run = simulate(scenario, swarm_controller('tree_connectivity', design, scenario.tree,
                                              scenario.positions),
                   period=period, stop_distance=scenario.radius)
    report = link_report(run.x, scenario.tree, scenario.radius)
    return report['connectivity_preserved'] and not run.diverged and \
        run.t[-1] >= scenario.duration - period / 2


def main() -> None:
    base = load_scenario(_common.ROOT / 'config' / 'scenarios' / 'default.yaml')
    scenario = Scenario(**{**base.__dict__, 'timestep': 0.0001})
    rows = []
    for label, pick in PICKS.items():
        design = theorem1_design(scenario, HeuristicParameters.from_mapping(pick, 6))
        kept = [h for h in PERIODS if keeps_links(scenario, design, h)]
        rows.append({'design': label, 'K_max_at_0': float(design.K0.max()),
                     'periods_kept': kept, 'longest': max(kept) if kept else None})
        print(rows[-1], flush=True)
    kept = []
    for h in PERIODS:
        design = auto_design(scenario.with_period(h))
        if design.feasible and keeps_links(scenario, design, h):
            kept.append(h)
    rows.append({'design': 'auto (redesigned per period)', 'periods_kept': kept,
                 'longest': max(kept) if kept else None})
    print(rows[-1], flush=True)
    naive = rows[0]['longest']
    table = markdown(
        ['design', 'periods [s] that keep every link', 'longest [s]', 'ratio to naive'],
        [(r['design'], ', '.join(f'{h:g}' for h in r['periods_kept']), r['longest'],
          (r['longest'] / naive) if (r['longest'] and naive) else '-') for r in rows])
    save('period', rows, table, '.venv/bin/python bench/bench_period.py')


if __name__ == '__main__':
    main()

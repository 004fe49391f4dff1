"""Random-scenario suite: links kept, smallest margin and following, for the three laws.

Offline sampled-data runs of the same law the slave nodes run (point masses, exact ZOH at the
scenario's period, the auto design of each scenario); 24 scenarios, N 4..20, planar and 3-D,
pushes of 0.5..1 f_bar in random directions for 10 s, then 10 s released.
Run: .venv/bin/python bench/bench_suite.py
"""

from __future__ import annotations

import _common  # noqa: F401  (import paths)
from _common import markdown, save
import numpy as np
from swarm_teleop_core.autodesign import auto_design
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.controllers import CONTROLLERS, swarm_controller
from swarm_teleop_core.generate import random_tree_scenario
from swarm_teleop_core.metrics import displacement_along, link_report, push_direction
from swarm_teleop_core.scenario import parse_scenario
from swarm_teleop_core.simulate import simulate

SCENARIOS = 24
# The soft explicit pick of config/scenarios/baseline_push.yaml (weak coupling B_i).
SOFT_PICK = {'rho': 0.0137, 'sigma': 0.0805, 'eta': 1.414, 'gamma': 5.436, 'zeta': 5.853,
             'Gamma': 259.3, 'B': 2.454, 'q_fraction': 0.224}


def run_all(scenario, design) -> dict:
    out = {}
    for name in CONTROLLERS:
        run = simulate(scenario, swarm_controller(name, design, scenario.tree, scenario.positions),
                       stop_distance=10 * scenario.radius)
        report = link_report(run.x, scenario.tree, scenario.radius)
        out[name] = {'links_kept': report['connectivity_preserved'] and not run.diverged,
                     'links_broken': sum(link['broken'] for link in report['links']),
                     'min_margin': report['min_margin'],
                     'displacement_along_f': displacement_along(run.x, push_direction(run.f))}
    return out


def summary(rows: list[dict], key: str) -> str:
    feasible = [r[key] for r in rows if r.get(key)]
    table = []
    for name in CONTROLLERS:
        kept = sum(r[name]['links_kept'] for r in feasible)
        margins = [r[name]['min_margin'] for r in feasible]
        moved = [r[name]['displacement_along_f'] for r in feasible]
        ratio = np.median([r[name]['displacement_along_f']
                           / r['tree_connectivity']['displacement_along_f'] for r in feasible])
        table.append((name, f'{kept}/{len(feasible)}', float(np.min(margins)),
                      float(np.median(margins)), float(np.median(moved)), float(ratio)))
    return markdown(['controller', 'runs keeping every link', 'smallest margin [m]',
                     'median margin [m]', 'median centroid displacement along f [m]',
                     'median displacement ratio to proposed'], table) + \
        f'\n\n{len(feasible)}/{len(rows)} scenarios had a feasible design.'


def main() -> None:
    rng = np.random.default_rng(2026)
    rows = []
    for k in range(SCENARIOS):
        n = int(rng.integers(4, 21))
        dim = 2 if k % 2 == 0 else 3
        data = random_tree_scenario(rng, n, dim=dim, push_fraction=float(rng.uniform(0.5, 1.0)))
        scenario = parse_scenario(data, f'suite[{k}]')
        design = auto_design(scenario)
        row = {'scenario': k, 'N': n, 'dim': dim}
        if design.feasible:
            row['auto'] = run_all(scenario, design)
        soft = theorem1_design(scenario, HeuristicParameters.from_mapping(SOFT_PICK, n))
        if soft.feasible:
            row['soft'] = run_all(scenario, soft)
        rows.append(row)
        print(f'scenario {k}: N={n} dim={dim} ' + '; '.join(
            f'{key}: ' + ', '.join(f'{c}={row[key][c]["links_kept"]}' for c in CONTROLLERS)
            for key in ('auto', 'soft') if key in row), flush=True)
    table = ('Auto design (`design: auto`):\n\n' + summary(rows, 'auto')
             + '\n\nSoft explicit pick (that of `baseline_push.yaml`, Q and P from Theorem 1):'
             '\n\n' + summary(rows, 'soft'))
    save('suite', rows, table, '.venv/bin/python bench/bench_suite.py')


if __name__ == '__main__':
    main()

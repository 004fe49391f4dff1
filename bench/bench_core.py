"""Core costs: one slave's law step against its degree; the auto design against N.

Run: .venv/bin/python bench/bench_core.py
"""

from __future__ import annotations

import time
import timeit

import _common  # noqa: F401  (import paths)
from _common import markdown, save
import numpy as np
from swarm_teleop_core.autodesign import auto_design
from swarm_teleop_core.generate import random_tree_scenario
from swarm_teleop_core.law import slave_law, SlaveGains
from swarm_teleop_core.scenario import parse_scenario


def law_rows() -> list[dict]:
    gains = SlaveGains(P=0.05, Q=0.05, r=1.0, sigma=0.2, rho=0.01, lambda2=1.0, c=0.0, eta=0.1,
                       gamma=0.1, zeta=1.0, B=50.0, D=3.0, Gamma_i=0.0, b_1=60.0)
    rng = np.random.default_rng(0)
    rows = []
    for degree in (1, 2, 4, 8, 16, 32):
        x, v = np.zeros(3), rng.normal(size=3)
        nb = rng.normal(size=(degree, 3)) * 0.2
        calls = 20000
        seconds = min(timeit.repeat(lambda: slave_law(x, v, nb, gains), number=calls, repeat=5))
        rows.append({'degree': degree, 'us_per_step': 1e6 * seconds / calls})
    base = rows[0]['us_per_step']
    for row in rows:
        row['ratio_to_degree_1'] = row['us_per_step'] / base
    return rows


def design_rows() -> list[dict]:
    rows = []
    for n in (4, 6, 12, 24, 48):
        data = random_tree_scenario(np.random.default_rng(n), n, dim=2)
        scenario = parse_scenario(data)
        started = time.perf_counter()
        design = auto_design(scenario)
        seconds = time.perf_counter() - started
        rows.append({'N': n, 'seconds': seconds, 'feasible': design.feasible,
                     'candidates_confirmed': (design.search or {}).get('confirmed')})
    base = rows[0]['seconds']
    for row in rows:
        row['ratio_to_N_4'] = row['seconds'] / base
    return rows


def main() -> None:
    law = law_rows()
    save('core_law_step', law, markdown(
        ['degree', 'us per law step', 'ratio to degree 1'],
        [(r['degree'], r['us_per_step'], r['ratio_to_degree_1']) for r in law]),
        '.venv/bin/python bench/bench_core.py')
    design = design_rows()
    save('core_auto_design', design, markdown(
        ['N', 'auto design [s]', 'ratio to N = 4', 'feasible'],
        [(r['N'], r['seconds'], r['ratio_to_N_4'], r['feasible']) for r in design]),
        '.venv/bin/python bench/bench_core.py')


if __name__ == '__main__':
    main()

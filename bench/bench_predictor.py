"""How well linearised predictors tell which designs keep every link with late relays.

For Theorem-1-feasible Sobol picks of the shipped default and random_tree_14 scenarios and
relay delays D = 1, 2, 4, 8, the truth is a sampled nonlinear run (an f_bar push along the
scenario's push for 8 s, relays D periods late: every link kept or not). The predictors say
"keeps" when the ZOH loop linearised with the delay has spectral radius below 1:

- x(0): linearised at x(0) at rest (0d95bb9's predictor);
- travelling: linearised at the travelling state under the push (``following``);
- both: the largest of the two (what ``autodesign`` uses).

Printed per scenario and predictor: agreement with the truth, false "keeps" (the predictor
passes a design that loses a link) and false "loses".
Run: .venv/bin/python bench/bench_predictor.py
"""

from __future__ import annotations

import _common  # noqa: F401  (import paths)
from _common import markdown, ROOT, save
from swarm_teleop_core.analysis import law_spectral_radius
from swarm_teleop_core.autodesign import AutoOptions, candidate_picks
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.following import follow_speed, push_direction_of, steady_push_state
from swarm_teleop_core.scenario import load_scenario
import numpy as np

DELAYS = (1, 2, 4, 8)
PICKS = 64


def main() -> None:
    rows = []
    for name in ('default', 'random_tree_14'):
        s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
        counts = {p: {'agree': 0, 'false_keep': 0, 'false_lose': 0}
                  for p in ('x(0)', 'travelling', 'both')}
        total = 0
        for pick in candidate_picks(AutoOptions(candidates=PICKS)):
            d = theorem1_design(s, HeuristicParameters.from_mapping(pick, s.n_slaves))
            if not d.feasible:
                continue
            d = d.replace(period=s.period)
            steady = steady_push_state(d, s.tree, s.f_bar * push_direction_of(s))
            if not steady.converged:
                continue
            v = np.broadcast_to(steady.velocity, s.positions.shape)
            for delay in DELAYS:
                at_x0 = law_spectral_radius(s.positions, s.velocities, s.tree, d.gains(),
                                            s.masses, s.period, delay)
                at_ts = law_spectral_radius(steady.positions, v, s.tree, d.gains(), s.masses,
                                            s.period, delay)
                truth = follow_speed(s, d, relay_delay=delay)['links_kept']
                total += 1
                for key, radius in (('x(0)', at_x0), ('travelling', at_ts),
                                    ('both', max(at_x0, at_ts))):
                    said = radius < 1.0
                    c = counts[key]
                    c['agree'] += said == truth
                    c['false_keep'] += said and not truth
                    c['false_lose'] += truth and not said
        for key, c in counts.items():
            rows.append({'scenario': name, 'predictor': key, 'cases': total, **c})
            print(rows[-1], flush=True)
    table = markdown(['scenario', 'predictor', 'cases (picks x delays)', 'agree',
                      'false keeps', 'false loses'],
                     [(r['scenario'], r['predictor'], r['cases'], r['agree'], r['false_keep'],
                       r['false_lose']) for r in rows])
    save('predictor', rows, f'Theorem-1-feasible picks of the first {PICKS} Sobol samples, '
         f'relay delays {DELAYS}, h = 20 ms; truth: an 8 s f_bar push, relays late:\n\n{table}',
         '.venv/bin/python bench/bench_predictor.py')


if __name__ == '__main__':
    main()

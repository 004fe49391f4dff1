"""What binds a design for relays D = 4 periods late: the validation beyond D.

For Theorem-1-feasible Sobol picks of the shipped default and random_tree_14 scenarios, the
follow speed with relays 4 periods late (docs/design.md, "Following") and whether the pick keeps
every link under the nine validation profiles (``validation.validation_profiles``) at 4, at 6
and at 8 periods (the design must keep all three: D, D + 2, 2 D). Printed per scenario: the
fastest pick kept at 4 only, at 4 and 6, and at 4, 6 and 8, against the issue's target (half of
the delay-free design's follow speed without delay) and today's `--relay-delay 4` design.
Run: .venv/bin/python bench/bench_delay_binding.py
"""

from __future__ import annotations

import math

import _common  # noqa: F401  (import paths)
from _common import markdown, ROOT, save
from swarm_teleop_core.autodesign import AutoOptions, candidate_picks, make_design
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.following import follow_speed
from swarm_teleop_core.metrics import link_report
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.simulate import simulate
from swarm_teleop_core.validation import validation_profiles

DELAY = 4
PICKS = 128


def kept_at(scenario, design, delay: int) -> bool:
    """Every validation profile keeps every link with relays ``delay`` periods late."""
    controller = swarm_controller('tree_connectivity', design, scenario.tree,
                                  scenario.positions)
    for profile in validation_profiles(scenario, design):
        run = simulate(scenario, controller, duration=8.0, stop_distance=scenario.radius,
                       relay_delay=delay, feedback=profile.force)
        if run.diverged or run.t[-1] < 8.0 - 0.5 * scenario.period or \
                not link_report(run.x, scenario.tree, scenario.radius)['connectivity_preserved']:
            return False
    return True


def scenario_rows(name: str) -> list[dict]:
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
    free = make_design(s)
    target = 0.5 * free.following['follow_speed']
    today = make_design(s.with_relay_delay(DELAY))
    today_speed = today.following['follow_speed'] if today.feasible else math.nan
    rows = []
    for pick in candidate_picks(AutoOptions(candidates=PICKS)):
        d = theorem1_design(s, HeuristicParameters.from_mapping(pick, s.n_slaves))
        if not d.feasible:
            continue
        d = d.replace(period=s.period)
        free_speed = follow_speed(s, d)['follow_speed']
        speed = follow_speed(s, d, relay_delay=DELAY)['follow_speed']
        if not speed > 0.5 * today_speed:  # a link lost, or far slower: not validated
            rows.append({'scenario': name, 'free_speed': free_speed, 'speed_at_4': speed,
                         'kept_4': False, 'kept_4_6': False, 'kept_4_6_8': False,
                         'target': target, 'today': today_speed})
            continue
        at4 = kept_at(s, d, DELAY)
        at6 = at4 and kept_at(s, d, DELAY + 2)
        at8 = at6 and kept_at(s, d, 2 * DELAY)
        rows.append({'scenario': name, 'free_speed': free_speed, 'speed_at_4': speed,
                     'kept_4': at4, 'kept_4_6': at6,
                     'kept_4_6_8': at8, 'target': target, 'today': today_speed})
        print(rows[-1], flush=True)
    return rows


def tables(rows: list[dict]) -> str:
    out = []
    for name in dict.fromkeys(r['scenario'] for r in rows):
        mine = [r for r in rows if r['scenario'] == name]

        def best(key: str) -> float:
            speeds = [r['speed_at_4'] for r in mine if r[key]]
            return max(speeds) if speeds else math.nan
        lost = [r for r in mine if not math.isfinite(r['speed_at_4'])]
        fast_free = [r for r in mine if r['free_speed'] >= r['target']]
        out.append([name, len(mine), len(lost), len(fast_free),
                    sum(math.isfinite(r['speed_at_4']) for r in fast_free),
                    max((r['speed_at_4'] for r in mine if math.isfinite(r['speed_at_4'])),
                        default=math.nan),
                    best('kept_4'), best('kept_4_6'), best('kept_4_6_8'), mine[0]['today'],
                    mine[0]['target']])
    return (f'Theorem-1-feasible Sobol picks (first {PICKS}); follow speeds [m/s] with relays '
            f'{DELAY} periods late (the f_bar push along the scenario\'s push); "kept at": every '
            'link under the nine validation profiles at those delays:\n\n' +
            markdown(['scenario', 'picks', 'lose a link in the push at D = 4',
                      'delay-free speed >= target', 'of those, keep the push at D = 4',
                      'fastest at D = 4 (push only)', 'kept at 4', 'kept at 4 and 6',
                      'kept at 4, 6 and 8 (required)', "today's --relay-delay 4 design",
                      'target (half the delay-free design\'s speed)'], out))


def main() -> int:
    rows = [row for name in ('default', 'random_tree_14') for row in scenario_rows(name)]
    save('delay_binding', rows, tables(rows), '.venv/bin/python bench/bench_delay_binding.py')
    return 0


if __name__ == '__main__':
    _common.main_or_tables('delay_binding', tables, main)

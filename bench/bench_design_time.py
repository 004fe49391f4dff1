"""Design time of ``design: auto``: today's build beside an earlier one, in one run.

Cases: the shipped scenarios, random point-mass trees of 6, 14, 24 and 48 slaves
(``generate.random_tree_scenario``, seed N) and random swarms of 4, 6 and 8 two- and three-link
planar arms (``generate.random_arm_scenario``, seed 100 + 10 N + links). For every case each
build designs once in its own process (``make_design``, no cache), the two builds alternating;
the wall time of the design call alone is measured, with the follow speed of the design. A
build that takes longer than ``--timeout`` seconds is stopped and reported as "> T".

Run: .venv/bin/python bench/bench_design_time.py --old-commit 51d092c [--timeout 150]
(``--old-commit`` is checked out into a temporary ``git worktree``; ``--old PATH`` uses a
checkout that exists). Both sides share the machine with whatever else runs on it.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time
from typing import Any

import _common  # noqa: F401  (import paths)
from _common import markdown, ROOT, save
import numpy as np
from swarm_teleop_core.generate import random_arm_scenario, random_tree_scenario
import yaml

SHIPPED = ('default', 'random_tree_14', 'eight_hosts', 'baseline_push', 'arms_2link',
           'arms_3link')
POINT_MASS = (6, 14, 24, 48)
ARMS = ((4, 2), (6, 2), (8, 2), (4, 3), (6, 3), (8, 3))

CHILD = r'''
import json, sys, time
sys.path.insert(0, sys.argv[1] + '/src/swarm_teleop_core')
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.scenario import load_scenario
scenario = load_scenario(sys.argv[2])
started = time.perf_counter()
design = make_design(scenario)
seconds = time.perf_counter() - started
following = design.following or {}
search = design.search or {}
print(json.dumps({'seconds': seconds, 'feasible': bool(design.feasible),
                  'follow_speed': following.get('follow_speed'),
                  'period': design.period, 'confirmed': search.get('confirmed'),
                  'psi_max': design.psi_max,
                  'gains': [float(design.rho), float(design.sigma), float(design.Q),
                            float(design.P), float(sum(design.B)), float(sum(design.D))],
                  'validation_runs': search.get('validation_runs'),
                  'budget': search.get('budget')}))
'''


def cases(directory: Path) -> list[tuple[str, str, Path]]:
    """(kind, name, scenario file) of every case."""
    out = [('shipped', name, ROOT / 'config' / 'scenarios' / f'{name}.yaml')
           for name in SHIPPED]
    for n in POINT_MASS:
        path = directory / f'point_mass_{n}.yaml'
        path.write_text(yaml.safe_dump(random_tree_scenario(np.random.default_rng(n), n),
                                       sort_keys=False))
        out.append(('point masses', f'random tree, {n} slaves', path))
    for n, links in ARMS:
        path = directory / f'arms_{n}x{links}.yaml'
        data = random_arm_scenario(np.random.default_rng(100 + 10 * n + links), n, links)
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        out.append(('arms', f'{n} {links}-link arms', path))
    return out


def design_once(root: Path, scenario: Path, timeout: float) -> dict[str, Any]:
    """One design by the build at ``root`` in its own process."""
    started = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, '-c', CHILD, str(root), str(scenario)],
                              capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, 'PYTHONPATH': ''})
    except subprocess.TimeoutExpired:
        return {'seconds': None, 'timed_out': timeout, 'wall': time.perf_counter() - started}
    if done.returncode != 0:
        return {'seconds': None, 'error': done.stderr.strip().splitlines()[-1:],
                'wall': time.perf_counter() - started}
    row = json.loads(done.stdout.strip().splitlines()[-1])
    row['wall'] = time.perf_counter() - started
    return row


def median_try(tries: list[dict[str, Any]]) -> dict[str, Any]:
    """The try of median time (a stopped or failed try counts as the slowest), with every
    try's seconds."""
    def key(row: dict[str, Any]) -> float:
        return row['seconds'] if row.get('seconds') is not None else float('inf')
    ordered = sorted(tries, key=key)
    row = dict(ordered[(len(ordered) - 1) // 2])
    row['all_seconds'] = [t.get('seconds') for t in tries]
    return row


def seconds_text(row: dict[str, Any]) -> str:
    if row.get('timed_out'):
        return f'> {row["timed_out"]:g}'
    if row.get('seconds') is None:
        return 'error'
    return f'{row["seconds"]:.1f}'


def speed_text(row: dict[str, Any]) -> str:
    speed = row.get('follow_speed')
    if row.get('seconds') is None:
        return '-'
    if not row.get('feasible'):
        return 'infeasible'
    return 'none' if speed is None else f'{speed:.3f}'


def same_text(row: dict[str, Any]) -> str:
    """Whether both builds chose the same design (gains and psi_max; '-' when one has none)."""
    old, new = row['old'], row['new']
    if old.get('seconds') is None or new.get('seconds') is None or 'gains' not in old:
        return '-'
    keys = [old.get('psi_max')] + list(old['gains']), [new.get('psi_max')] + list(new['gains'])
    return 'yes' if np.allclose(*keys, rtol=1e-9, atol=0.0) else 'no'


def psi_text(row: dict[str, Any]) -> str:
    psi = row.get('psi_max')
    return '-' if row.get('seconds') is None or psi is None else f'{psi:.4g}'


def tables(rows: list[dict[str, Any]]) -> str:
    return markdown(
        ['kind', 'case', 'N', 'before [s]', 'now [s]', 'follow speed before', 'follow speed now',
         'psi_max before', 'psi_max now', 'same design'],
        [(r['kind'], r['case'], r['n_slaves'], seconds_text(r['old']), seconds_text(r['new']),
          speed_text(r['old']), speed_text(r['new']), psi_text(r['old']), psi_text(r['new']),
          same_text(r)) for r in rows])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--old', default=None, help='checkout of the earlier build')
    parser.add_argument('--old-commit', default=None, help='commit of the earlier build '
                        '(checked out into a temporary git worktree)')
    parser.add_argument('--timeout', type=float, default=150.0,
                        help='seconds a build may take per case (default 150)')
    parser.add_argument('--only', default=None, help='run the cases whose name contains this '
                        '(saved as design_time_rerun unless --name)')
    parser.add_argument('--repeat', type=int, default=1, help='designs per build and case, '
                        'the builds alternating (the table gives the medians; default 1)')
    parser.add_argument('--name', default=None, help='results file name (bench/results)')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(args.old) if args.old else None
        if old is None:
            if not args.old_commit:
                parser.error('give --old PATH or --old-commit COMMIT')
            old = Path(tmp) / 'old'
            subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', str(old),
                            args.old_commit], check=True, capture_output=True)
        commit = subprocess.run(['git', '-C', str(old), 'rev-parse', '--short', 'HEAD'],
                                capture_output=True, text=True).stdout.strip()
        now = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--short', 'HEAD'],
                             capture_output=True, text=True).stdout.strip()
        rows = []
        try:
            for kind, name, path in cases(Path(tmp)):
                if args.only and args.only not in name:
                    continue
                n = len(yaml.safe_load(path.read_text())['slaves'])
                tries: dict[str, list[dict[str, Any]]] = {'old': [], 'new': []}
                for _ in range(max(1, args.repeat)):
                    tries['old'].append(design_once(old, path, args.timeout))
                    tries['new'].append(design_once(ROOT, path, args.timeout))
                row = {'kind': kind, 'case': name, 'n_slaves': n,
                       'old': median_try(tries['old']), 'new': median_try(tries['new'])}
                if args.repeat > 1:
                    row['tries'] = tries
                rows.append(row)
                print(json.dumps(row), flush=True)
        finally:
            if not args.old:
                subprocess.run(['git', '-C', str(ROOT), 'worktree', 'remove', '--force',
                                str(old)], capture_output=True)
    command = ('.venv/bin/python bench/bench_design_time.py ' +
               (f'--old-commit {args.old_commit}' if args.old_commit else f'--old {args.old}')
               + f' --timeout {args.timeout:g}' + (f' --only "{args.only}"' if args.only else '')
               + (f' --repeat {args.repeat}' if args.repeat > 1 else '')
               + (f' --name {args.name}' if args.name else ''))
    for row in rows:
        row['builds'] = {'old': commit, 'new': now}
    name = args.name or ('design_time' if not args.only else 'design_time_rerun')
    repeat = f'{args.repeat} designs per build and case, the median shown (of two: the ' \
        'faster); ' \
        if args.repeat > 1 else ''
    save(name, rows, tables(rows) + f'\n\nbefore: {commit}, now: {now}; {repeat}'
         f'each design in its own process, the two builds alternating; the machine (2 cores) '
         'was shared with other jobs while it ran.', command)
    return 0


if __name__ == '__main__':
    sys.exit(main())

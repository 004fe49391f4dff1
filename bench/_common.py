"""Shared helpers of the benchmarks: import paths, result files, markdown tables."""

from __future__ import annotations

from contextlib import contextmanager
import itertools
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Iterator, Sequence

ROOT = Path(__file__).resolve().parents[1]
for _package in ('swarm_teleop_core', 'swarm_ros_common', 'world_sim_node',
                 'swarm_slave_node', 'master_bridge_node', 'swarm_bringup'):
    sys.path.insert(0, str(ROOT / 'src' / _package))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
RESULTS = ROOT / 'bench' / 'results'
_runs = itertools.count()


def write_random_scenario(directory: Path, n: int, seed: int, **kwargs: Any) -> Path:
    """A random planar tree scenario (``generate.random_tree_scenario``) as a YAML file."""
    import numpy as np
    from swarm_teleop_core.generate import random_tree_scenario
    import yaml
    path = Path(directory) / f'random_{n}_{seed}.yaml'
    data = random_tree_scenario(np.random.default_rng(seed), n, dim=2, **kwargs)
    path.write_text(yaml.safe_dump(data))
    return path


@contextmanager
def experiment(scenario: Path, *args: str) -> Iterator[tuple[dict[str, Any], Path]]:
    """Run the experiment runner (real processes, own domain) on ``scenario``; yield its
    metrics and output directory, which lives until the block ends."""
    from swarm_bringup.processes import executable, ros_environment
    domain = 1 + (os.getpid() + 3 * next(_runs)) % 100
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        done = subprocess.run(
            [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
             '--no-plots', '--domain-id', str(domain), *args],
            capture_output=True, text=True, env=ros_environment(domain), timeout=1800)
        if done.returncode != 0:
            raise SystemExit(f'{scenario.name} {" ".join(args)}: run failed:\n'
                             f'{done.stderr[-2000:]}')
        yield json.loads((out / 'metrics.json').read_text()), out


def alternated(rounds: int, names: Sequence[str],
               run_one: Callable[[str, int], dict[str, Any]]) -> list[dict[str, Any]]:
    """Each configuration once per round, in turn, so that the machine's drift hits all of
    them alike; every row is printed as it comes."""
    rows = []
    for k in range(rounds):
        for name in names:
            rows.append(run_one(name, k))
            print(json.dumps(rows[-1]), flush=True)
    return rows


def machine() -> dict[str, Any]:
    return {'python': platform.python_version(), 'cpus': os.cpu_count(),
            'machine': platform.machine(), 'date': time.strftime('%Y-%m-%d')}


def save(name: str, rows: list[dict[str, Any]], table: str, command: str) -> None:
    """bench/results/NAME.json and NAME.md (the table the README quotes)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f'{name}.json').write_text(json.dumps(
        {'command': command, 'machine': machine(), 'rows': rows}, indent=1))
    (RESULTS / f'{name}.md').write_text(f'`{command}`\n\n{table}\n')
    print(table)


def markdown(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f'{v:.4g}'
        return str(v)
    lines = ['| ' + ' | '.join(headers) + ' |', '|' + '---|' * len(headers)]
    lines += ['| ' + ' | '.join(fmt(v) for v in row) + ' |' for row in rows]
    return '\n'.join(lines)


def main_or_tables(name: str, tables: Any, main: Any) -> None:
    """``--tables``: rebuild NAME.md from the saved rows with ``tables(rows)``; else run
    ``main()`` and exit with its code."""
    if sys.argv[1:] == ['--tables']:
        saved = json.loads((RESULTS / f'{name}.json').read_text())
        save(name, saved['rows'], tables(saved['rows']), saved['command'])
    else:
        sys.exit(main())

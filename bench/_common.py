"""Shared helpers of the benchmarks: import paths, result files, markdown tables."""

from __future__ import annotations

import json
import os
from pathlib import Path
import platform
import sys
import time
from typing import Any, Sequence

ROOT = Path(__file__).resolve().parents[1]
for _package in ('swarm_teleop_core', 'swarm_ros_common', 'world_sim_node',
                 'swarm_slave_node', 'master_bridge_node', 'swarm_bringup'):
    sys.path.insert(0, str(ROOT / 'src' / _package))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
RESULTS = ROOT / 'bench' / 'results'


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

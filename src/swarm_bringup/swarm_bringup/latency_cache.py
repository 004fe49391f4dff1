"""The pose -> force latency a realtime design covers, as measured on this host for this swarm.

Every realtime run records the pose -> force latency it measured (median and p99) in
``$XDG_CACHE_HOME/swarm_teleop/latency/`` (``~/.cache`` when unset or not absolute), one JSON
file per *layout*: the host name, N, h, slaves per process, the placement on hosts, the
middleware, the executor and the plant (``layout_of``). A later run of the same layout designs
for the (upper) median p99 of the last ``KEPT_RUNS`` runs younger than ``MAX_AGE_S``, with the
margin of ``validation.covered_latency``: one run on a loaded machine (a p99 of 233 ms among
runs of 11 to 23 ms was seen) does not make every later design cover it, or fail for it; a
run whose own p99 exceeds what its design covered says so (``--on-latency``);
``experiment --calibrate SECONDS`` measures it first in a short run (docs/design.md,
"Realtime: the latency as measured").
"""

from __future__ import annotations

from dataclasses import dataclass
import datetime
import hashlib
import json
import os
from pathlib import Path
import socket
import tempfile
from typing import Any, Mapping

KEPT_RUNS = 5  # the runs of a layout kept: the design covers their median p99
MAX_AGE_S = 7 * 24 * 3600.0  # a measurement older than a week is not used (refreshed)
CACHE_SUBDIR = Path('swarm_teleop') / 'latency'


@dataclass(frozen=True)
class Measured:
    """The latency of a layout as measured: the upper median of the kept runs' p99 [s] and of
    their medians [s], and how many runs it comes from."""

    p99: float
    median: float
    runs: int


CACHE_VARIABLE = 'SWARM_TELEOP_LATENCY_CACHE'  # a directory instead (the tests: one per test)


def cache_dir() -> Path:
    """``$SWARM_TELEOP_LATENCY_CACHE`` when set (absolute), else
    ``$XDG_CACHE_HOME/swarm_teleop/latency`` (XDG rules, as the design cache)."""
    own = os.environ.get(CACHE_VARIABLE, '')
    if own and os.path.isabs(own):
        return Path(own)
    base = os.environ.get('XDG_CACHE_HOME', '')
    root = Path(base) if base and os.path.isabs(base) else Path.home() / '.cache'
    return root / CACHE_SUBDIR


def layout_of(n_slaves: int, period: float, slaves_per_process: int,
              placement: Mapping[int, tuple[int, ...]], rmw: str, executor: str,
              plant: str, host: str | None = None) -> dict[str, Any]:
    """What the latency depends on: the host, the swarm's size and period, its processes."""
    return {'host': host or socket.gethostname(), 'n_slaves': int(n_slaves),
            'period': float(period), 'slaves_per_process': int(slaves_per_process),
            'placement': {str(k): list(v) for k, v in sorted(placement.items())},
            'rmw': rmw, 'executor': executor, 'plant': plant}


def _path(layout: Mapping[str, Any]) -> Path:
    key = hashlib.sha256(json.dumps(layout, sort_keys=True).encode()).hexdigest()[:24]
    return cache_dir() / f'{key}.json'


def _runs(path: Path) -> list[dict[str, Any]]:
    try:
        data = json.loads(path.read_text())
        runs = data.get('runs', []) if isinstance(data, dict) else []
        return [r for r in runs if isinstance(r, dict)]
    except (OSError, ValueError):
        return []


def measured(layout: Mapping[str, Any], now: float | None = None) -> Measured | None:
    """The layout's latency from its recent runs, or None when none was measured (or every
    measurement is older than ``MAX_AGE_S``)."""
    now = datetime.datetime.now(datetime.timezone.utc).timestamp() if now is None else now
    fresh = []
    for run in _runs(_path(layout)):
        try:
            p99, median, when = float(run['p99_ms']), float(run['median_ms']), float(run['time'])
        except (KeyError, TypeError, ValueError):
            continue
        if now - when <= MAX_AGE_S and p99 >= 0 and median >= 0:
            fresh.append((p99, median))
    if not fresh:
        return None
    return Measured(_upper_median([p for p, _ in fresh]) / 1e3,
                    _upper_median([m for _, m in fresh]) / 1e3, len(fresh))


def _upper_median(values: list[float]) -> float:
    return sorted(values)[len(values) // 2]


def record(layout: Mapping[str, Any], p99_ms: float, median_ms: float, source: str,
           now: float | None = None) -> Path:
    """Add a run's measurement to its layout's file (the last ``KEPT_RUNS`` are kept); the
    file is replaced atomically."""
    now = datetime.datetime.now(datetime.timezone.utc).timestamp() if now is None else now
    path = _path(layout)
    path.parent.mkdir(parents=True, exist_ok=True)
    runs = _runs(path) + [{'time': now, 'p99_ms': float(p99_ms),
                           'median_ms': float(median_ms), 'run': source}]
    text = json.dumps({'layout': dict(layout), 'runs': runs[-KEPT_RUNS:]}, indent=1)
    handle, name = tempfile.mkstemp(dir=path.parent, suffix='.tmp')
    with os.fdopen(handle, 'w') as out:
        out.write(text)
    os.replace(name, path)
    return path

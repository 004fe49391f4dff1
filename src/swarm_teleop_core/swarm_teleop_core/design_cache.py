"""Designed once: the design cache, and the check that a design belongs to a scenario.

A design is kept in ``$XDG_CACHE_HOME/swarm_teleop/designs/`` (``~/.cache`` when the variable
is unset or not absolute; never next to the scenario), one JSON file per key. The key is a
SHA-256 of what the design depends on: the scenario's content (every parsed field but its
name, description and file name), what it is designed for (period, relay and compute
delays, the lateness covered, a driven session), the search options and budget, and
``DESIGN_VERSION`` (raised whenever the design code changes what it returns). Processes on one
machine that need the same design take a lock on its key (``fcntl.flock``): the first designs,
the others wait and read its file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from pathlib import Path
import tempfile
from typing import Any, IO

import numpy as np

from .design import Design, jsonable
from .errors import ScenarioError
from .scenario import Scenario

DESIGN_VERSION = '3'  # raise when the design code changes what it returns
CACHE_SUBDIR = Path('swarm_teleop') / 'designs'


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/swarm_teleop/designs`` (XDG base directory rules: a relative or
    empty value is ignored, then ``~/.cache``)."""
    base = os.environ.get('XDG_CACHE_HOME', '')
    root = Path(base) if base and os.path.isabs(base) else Path.home() / '.cache'
    return root / CACHE_SUBDIR


def scenario_content(scenario: Scenario) -> dict[str, Any]:
    """Everything of a scenario the design depends on (not its name or file)."""
    return jsonable({
        'dim': scenario.dim, 'radius': scenario.radius, 'epsilon': scenario.epsilon,
        'positions': scenario.positions, 'velocities': scenario.velocities,
        'models': [m.describe() for m in scenario.slave_models],
        'tree': scenario.tree.edge_array, 'f_bar': scenario.f_bar,
        'profile': [[seg.until, seg.force] for seg in scenario.profile],
        'period': scenario.period, 'design': scenario.design, 'duration': scenario.duration,
        'timestep': scenario.timestep, 'relay_delay_steps': scenario.relay_delay_steps})


def design_key(scenario: Scenario, request: dict[str, Any]) -> str:
    """The cache key of a design request (module docstring)."""
    text = json.dumps({'version': DESIGN_VERSION, 'scenario': scenario_content(scenario),
                       'request': jsonable(request)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def request_of(compute_delay: float, lateness: Any, options: Any, budget: float,
               driven: bool) -> dict[str, Any]:
    """The design options of a request, as the key sees them."""
    return {'compute_delay': compute_delay,
            'lateness': dataclasses.asdict(lateness) if lateness is not None else None,
            'options': dataclasses.asdict(options) if options is not None else None,
            'budget': budget if math.isfinite(budget) else None, 'driven': bool(driven)}


class _Lock:
    """An exclusive ``flock`` on ``path`` for a with-block (released when the file closes,
    also when the process dies)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.handle: IO[str] | None = None

    def __enter__(self) -> '_Lock':
        import fcntl
        self.handle = open(self.path, 'a', encoding='utf-8')
        fcntl.flock(self.handle.fileno(), fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.handle is not None:
            self.handle.close()


def load_cached(path: Path) -> Design | None:
    """The design in a cache file, or None when it is missing or unreadable (then it is made
    again and the file replaced)."""
    try:
        return Design.from_dict(json.loads(path.read_text(encoding='utf-8')))
    except (OSError, ValueError, TypeError, KeyError):
        return None


def store(path: Path, design: Design) -> None:
    """Write atomically (a reader never sees half a file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix='.tmp')
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as handle:
            json.dump(jsonable(design.to_dict()), handle)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cached(scenario: Scenario, request: dict[str, Any], make: Any,
           use_cache: bool = True) -> tuple[Design, str]:
    """The design of ``request`` from the cache, or ``make()`` stored there: (design, where:
    'cache FILE', 'designed, cached in FILE', or 'designed, not cached (why)')."""
    if not use_cache:
        return make(), 'designed, not cached (--no-cache)'
    folder = cache_dir()
    key = design_key(scenario, request)
    path = folder / f'{key}.json'
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock = _Lock(folder / f'{key}.lock')
        lock.__enter__()
    except OSError as exc:
        return make(), f'designed, not cached ({folder}: {exc.strerror or exc})'
    try:
        found = load_cached(path) if path.is_file() else None
        if found is not None:
            return found, f'cache {path}'
        design = make()
        try:
            store(path, design)
        except OSError as exc:
            return design, f'designed, not cached ({path}: {exc.strerror or exc})'
        return design, f'designed, cached in {path}'
    finally:
        lock.__exit__()


def scenario_signature(scenario: Scenario) -> dict[str, Any]:
    """What a design must share with the scenario it runs on: radius, epsilon, tree and the
    slaves' masses (each model's description: its masses, links, bounds)."""
    return jsonable({'radius': scenario.radius, 'epsilon': scenario.epsilon,
                     'n_slaves': scenario.n_slaves, 'tree': scenario.tree.edge_array,
                     'masses': scenario.masses,
                     'models': [m.describe() for m in scenario.slave_models]})


def check_design_matches(design: Design, scenario: Scenario, source: str) -> None:
    """Refuse (ScenarioError naming the design file and the field) a design made for another
    scenario: another radius, epsilon, number of slaves, tree or masses."""
    mine = scenario_signature(scenario)
    theirs = design.made_for or {}
    if len(design.B) != scenario.n_slaves:
        raise ScenarioError(source, 'B', f'design is for {len(design.B)} slaves, the '
                            f'scenario {scenario.source} has {scenario.n_slaves}')
    for field, value, want in (('r', design.r, scenario.radius),
                               ('epsilon', design.epsilon, scenario.epsilon)):
        if not math.isclose(value, want, rel_tol=1e-12, abs_tol=0.0):
            raise ScenarioError(source, field, f'design is for {field} = {value:g}, the '
                                f'scenario {scenario.source} has {want:g}')
    if 'tree' in theirs and [list(map(int, e)) for e in theirs['tree']] != mine['tree']:
        raise ScenarioError(source, 'scenario.tree', f'design is for the tree '
                            f'{_edges(theirs["tree"])}, the scenario {scenario.source} has '
                            f'{_edges(mine["tree"])}')
    if 'masses' in theirs and not _same_numbers(theirs['masses'], mine['masses']):
        raise ScenarioError(source, 'scenario.masses', f'design is for the masses '
                            f'{_numbers(theirs["masses"])}, the scenario {scenario.source} '
                            f'has {_numbers(mine["masses"])}')
    if 'models' in theirs and theirs['models'] != mine['models']:
        which = next(k for k, (a, b) in enumerate(zip(theirs['models'], mine['models']))
                     if a != b) if len(theirs['models']) == len(mine['models']) else 0
        raise ScenarioError(source, 'scenario.models', f'design is for other slave models '
                            f'(slave {which + 1} differs from the scenario {scenario.source})')
    lam1, lam2 = np.asarray(design.lambda1, dtype=float), np.asarray(design.lambda2,
                                                                     dtype=float)
    want1 = np.array([m.inertia_bounds[0] for m in scenario.slave_models])
    want2 = np.array([m.inertia_bounds[1] for m in scenario.slave_models])
    if not (np.allclose(lam1, want1, rtol=1e-9) and np.allclose(lam2, want2, rtol=1e-9)):
        raise ScenarioError(source, 'lambda1', f'design is for inertia bounds (masses) '
                            f'{_numbers(lam1)}..{_numbers(lam2)}, the scenario '
                            f'{scenario.source} has {_numbers(want1)}..{_numbers(want2)}')


def _same_numbers(a: Any, b: Any) -> bool:
    """Equal lists of numbers, None where a model has no single mass (an arm)."""
    x = np.array([math.nan if v is None else v for v in a], dtype=float)
    y = np.array([math.nan if v is None else v for v in b], dtype=float)
    return x.shape == y.shape and bool(np.allclose(x, y, rtol=1e-12, atol=0.0, equal_nan=True))


def _edges(edges: Any) -> str:
    return '[' + ', '.join(f'{int(a) + 1}-{int(b) + 1}' for a, b in edges) + ']'


def _numbers(values: Any) -> str:
    return '[' + ', '.join(f'{float(v):.4g}' for v in np.asarray(values).ravel()) + ']'

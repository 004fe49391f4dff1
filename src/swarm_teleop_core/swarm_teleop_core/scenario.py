"""Scenario files: loading and validation (Assumptions 1 and 2 of the paper).

A scenario is the one source of truth shared by the design tool, every node and every test.
Every problem is reported as a :class:`ScenarioError` naming the file, the field and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from .errors import ScenarioError
from .graph import spanning_tree_problems, Tree
from .models import all_point_masses, coordinate_unit, DEFAULT_MODEL, MODELS, PointMass

DESIGN_KEYS = ('rho', 'sigma', 'eta', 'gamma', 'zeta', 'Gamma', 'B', 'Q', 'P',
               'K_margin', 'D_extra', 'q_fraction')
PER_SLAVE_KEYS = ('eta', 'gamma', 'zeta', 'B', 'D_extra')
REQUIRED_DESIGN_KEYS = ('rho', 'sigma', 'eta', 'gamma', 'zeta', 'Gamma', 'B')

TOP_KEYS = {'name': False, 'dim': True, 'radius': True, 'epsilon': True, 'slaves': True,
            'tree': True, 'operator': True, 'control': True, 'sim': True, 'description': False}
SLAVE_KEYS = {'mass': True, 'position': True, 'velocity': False}  # a point mass's keys
COMMON_SLAVE_KEYS = {'model': False, 'position': True, 'velocity': False}
OPERATOR_KEYS = {'f_bar': True, 'profile': True}
SEGMENT_KEYS = {'until': True, 'force': True}
CONTROL_KEYS = {'period': True, 'design': True, 'relay_delay_steps': False}
SIM_KEYS = {'duration': True, 'timestep': True}


@dataclass(frozen=True)
class ForceSegment:
    """Constant operator force on slave 1 until sim time ``until``."""

    until: float
    force: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; slave ids are 1-based in files and 0-based in arrays."""

    name: str
    dim: int
    radius: float
    epsilon: float
    masses: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    tree: Tree
    f_bar: float
    profile: tuple[ForceSegment, ...]
    period: float
    design: str | dict[str, Any]
    duration: float
    timestep: float
    relay_delay_steps: int = 0
    source: str = '<memory>'
    raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    models: tuple[Any, ...] = ()  # one slave model per slave (models/); () = point masses
    # the communication radius between bodies [m]; ``radius`` is the law's, r - 2 d_max for
    # unicycles (their look-ahead points), else the same (0: the same)
    body_radius: float = 0.0

    @property
    def comm_radius(self) -> float:
        """r between the bodies (the scenario's ``radius``)."""
        return self.body_radius or self.radius

    @property
    def radius_allowance(self) -> float:
        """r - the law's radius: 2 d_max for unicycles, else 0."""
        return self.comm_radius - self.radius

    @property
    def n_slaves(self) -> int:
        return int(self.masses.shape[0])

    @property
    def slave_models(self) -> tuple[Any, ...]:
        """The slaves' models (``models/``): point masses of ``masses`` unless given."""
        return self.models or tuple(PointMass(float(m)) for m in self.masses)

    @property
    def unit(self) -> str:
        """The unit of the coordinates, r, link lengths and margins, from the slaves'
        models: 'm' for point masses, 'rad' for joint-space arms."""
        return coordinate_unit(self.slave_models)

    @property
    def point_masses_only(self) -> bool:
        """True when every slave is a point mass (the exact-ZOH paths apply)."""
        return all_point_masses(self.slave_models)

    def operator_force(self, t: float) -> np.ndarray:
        """Piecewise-constant profile force at sim time t (zero after the last segment)."""
        for segment in self.profile:
            if t < segment.until:
                return segment.force.copy()
        return np.zeros(self.dim)

    def with_period(self, period: float) -> 'Scenario':
        """The same scenario with another control period."""
        if not (math.isfinite(period) and period > 0.0):
            raise ScenarioError(self.source, 'control.period',
                                f'must be a positive finite number, got {period!r}')
        raw = dict(self.raw)
        raw['control'] = dict(raw.get('control', {}), period=period)
        return Scenario(**{**self.__dict__, 'period': float(period), 'raw': raw})

    def with_duration(self, duration: float) -> 'Scenario':
        """The same scenario, simulated for ``duration`` seconds."""
        if not (math.isfinite(duration) and duration > 0.0):
            raise ScenarioError(self.source, 'sim.duration',
                                f'must be a positive finite number, got {duration!r}')
        raw = dict(self.raw)
        raw['sim'] = dict(raw.get('sim', {}), duration=float(duration))
        return Scenario(**{**self.__dict__, 'duration': float(duration), 'raw': raw})

    def with_relay_delay(self, steps: int) -> 'Scenario':
        """The same scenario, designed for neighbour relays ``steps`` control periods late."""
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ScenarioError(self.source, 'control.relay_delay_steps',
                                f'must be a non-negative integer, got {steps!r}')
        raw = dict(self.raw)
        raw['control'] = dict(raw.get('control', {}), relay_delay_steps=steps)
        return Scenario(**{**self.__dict__, 'relay_delay_steps': steps, 'raw': raw})

    def with_design(self, design: str | dict[str, Any]) -> 'Scenario':
        """The same scenario with another design entry (validated)."""
        checked = _design(self.source, design, self.n_slaves)
        raw = dict(self.raw)
        raw['control'] = dict(raw.get('control', {}), design=design)
        return Scenario(**{**self.__dict__, 'design': checked, 'raw': raw})


def repository_root(start: Path | None = None) -> Path | None:
    """The working tree of this repository that ``start`` (default: the current directory)
    is in: the nearest directory at or above it with ``config/scenarios/`` and
    ``src/swarm_bringup/package.xml``; None outside one."""
    here = Path.cwd() if start is None else Path(start)
    for folder in (here, *here.parents):
        if (folder / 'config' / 'scenarios').is_dir() and \
                (folder / 'src' / 'swarm_bringup' / 'package.xml').is_file():
            return folder
    return None


def resolve_config(path: str, kind: str = 'scenarios',
                   start: Path | None = None) -> tuple[str, str | None]:
    """(the file ``path`` names, a warning or None). ``path`` itself when it exists; else,
    from inside a working tree of this repository (``repository_root``), that tree's file of
    that name (``ROOT/path`` or ``ROOT/config/KIND/path``), so an edited or new scenario is
    read; else the copy installed with swarm_bringup (share/swarm_bringup/config/KIND/), so
    ``default.yaml`` is found from any directory; else ``path`` unchanged (for the loader to
    report). The warning says when the working tree's file and the installed one differ."""
    if not path or Path(path).exists() or Path(path).is_absolute():
        return path, None
    installed = _installed_file(path, kind)
    root = repository_root(start)
    if root is not None:
        for candidate in (root / path, root / 'config' / kind / path):
            if candidate.is_file():
                warning = None
                if installed is not None and installed.read_bytes() != candidate.read_bytes():
                    warning = (f'{path}: reading {candidate} (this working tree); the installed '
                               f'copy {installed} differs (`make setup` installs this one)')
                return str(candidate), warning
    return (str(installed) if installed is not None else path), None


_WARNED: set[str] = set()


def installed_config(path: str, kind: str = 'scenarios') -> str:
    """The file ``path`` names (``resolve_config``); its warning, once per file, on stderr."""
    found, warning = resolve_config(path, kind)
    if warning is not None and warning not in _WARNED:
        import sys
        _WARNED.add(warning)
        print(f'warning: {warning}', file=sys.stderr, flush=True)
    return found


def _installed_file(path: str, kind: str) -> Path | None:
    """The file of that name installed with swarm_bringup, or None (ament_index_python
    only: no rclpy here)."""
    try:
        from ament_index_python.packages import get_package_share_directory, \
            PackageNotFoundError
    except ImportError:  # no ROS at all: only paths as given
        return None
    try:
        share = Path(get_package_share_directory('swarm_bringup'))
    except PackageNotFoundError:
        return None
    for candidate in (share / path, share / 'config' / kind / path):
        if candidate.is_file():
            return candidate
    return None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as exc:
        raise ScenarioError(source, '', f'cannot read file ({exc.strerror})') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or 'syntax error'
        raise ScenarioError(source, '', f'invalid YAML{where}: {problem}') from None
    return parse_scenario(data, source)


def parse_scenario(data: Any, source: str = '<memory>') -> Scenario:
    """Validate an already-parsed scenario mapping; every problem found is reported at once
    (checks that depend on a field already found wrong are skipped)."""
    found = _Problems(source)
    if data is None:
        raise ScenarioError(source, '', 'the file is empty: a scenario is a mapping with dim, '
                            'radius, epsilon, slaves, tree, operator, control and sim')
    if not isinstance(data, dict):
        raise ScenarioError(source, '', f'the top level must be a mapping, got {_type(data)}')
    top = found.mapping('', data, TOP_KEYS)
    dim = found.take(lambda: _dim(source, top['dim'])) if 'dim' in top else None
    radius = found.take(lambda: _positive(source, 'radius', top['radius'])) \
        if 'radius' in top else None
    epsilon = found.take(lambda: _positive(source, 'epsilon', top['epsilon'])) \
        if 'epsilon' in top else None
    if radius is not None and epsilon is not None and epsilon >= radius:
        found.add('epsilon', f'must be smaller than radius {radius:g}, got {epsilon:g}')
    name = top.get('name', Path(source).stem)
    if not isinstance(name, str):
        found.add('name', f'must be a string, got {_type(name)}')

    masses, positions, velocities, n_slaves, models = _slaves(found, top.get('slaves'), dim)
    body_radius = radius
    allowance = max((m.radius_allowance for m in models), default=0.0)
    if radius is not None and allowance > 0.0:  # unicycles: the law's radius is r - 2 d_max
        radius = radius - allowance
        if not radius > 0.0:
            found.add('radius', f'{body_radius:g} leaves no room for the look-ahead allowance '
                      f'2d = {allowance:g} (the design uses r - 2d)')
            radius = None
        elif epsilon is not None and epsilon >= radius:
            found.add('epsilon', f'must be smaller than r - 2d = {radius:g} (r = '
                      f'{body_radius:g}, 2d = {allowance:g}), got {epsilon:g}')
    edges = found.take(lambda: _tree_edges(source, top['tree'], n_slaves)) \
        if 'tree' in top and n_slaves else None
    tree = None
    if edges is not None:
        problems = spanning_tree_problems(n_slaves, edges)
        for problem in problems:
            found.add('tree', problem)
        tree = Tree(n_slaves, edges) if not problems else None
    if edges is not None and positions is not None and radius is not None and \
            epsilon is not None:  # checked even when the edges are no tree: one run, every problem
        max_link = radius - epsilon
        for i, j in dict.fromkeys(e for e in edges if e[0] != e[1]):
            length = float(np.linalg.norm(positions[i] - positions[j]))
            if not length < max_link:
                what = 'radius - epsilon' if body_radius == radius else \
                    f'r - 2d - epsilon (look-ahead points; r = {body_radius:g})'
                found.add('tree', f'initial link {i + 1}-{j + 1} has length {length:.6g}, which '
                          f'is not strictly shorter than {what} = {max_link:.6g} '
                          '(Assumption 1)')

    f_bar, profile = None, None
    operator = found.mapping('operator', top['operator'], OPERATOR_KEYS) \
        if 'operator' in top else {}
    if 'f_bar' in operator:
        f_bar = found.take(lambda: _positive(source, 'operator.f_bar', operator['f_bar']))
    if 'profile' in operator and dim is not None and f_bar is not None:
        profile = found.take(lambda: _profile(source, operator['profile'], dim, f_bar))

    control = found.mapping('control', top['control'], CONTROL_KEYS) \
        if 'control' in top else {}
    period = found.take(lambda: _positive(source, 'control.period', control['period'])) \
        if 'period' in control else None
    design = found.take(lambda: _design(source, control['design'], n_slaves)) \
        if 'design' in control and n_slaves else None
    relay_delay = found.take(lambda: _delay_steps(source, control.get('relay_delay_steps', 0)))

    sim = found.mapping('sim', top['sim'], SIM_KEYS) if 'sim' in top else {}
    duration = found.take(lambda: _positive(source, 'sim.duration', sim['duration'])) \
        if 'duration' in sim else None
    timestep = found.take(lambda: _positive(source, 'sim.timestep', sim['timestep'])) \
        if 'timestep' in sim else None
    if timestep is not None and period is not None:
        ratio = period / timestep
        if timestep > period:
            found.add('sim.timestep',
                      f'{timestep:g} s is longer than the control period {period:g} s')
        elif abs(ratio - round(ratio)) > 1e-6 * ratio:
            found.add('sim.timestep', f'the control period {period:g} s must be a whole number '
                      f'of physics steps of {timestep:g} s')
    found.raise_if_any()
    # every field is known here: a required key missing or wrong was a problem, raised above
    assert dim is not None and radius is not None and epsilon is not None and \
        tree is not None and f_bar is not None and profile is not None and \
        period is not None and design is not None and duration is not None and \
        timestep is not None
    return Scenario(name=name, dim=dim, radius=radius, epsilon=epsilon,
                    masses=np.array(masses), positions=positions,
                    velocities=np.array(velocities), tree=tree, f_bar=f_bar,
                    profile=profile, period=period, design=design, duration=duration,
                    timestep=timestep, relay_delay_steps=relay_delay, source=source, raw=top,
                    models=models, body_radius=body_radius if body_radius is not None else 0.0)


class _Problems:
    """Collects (field, reason) pairs while validation goes on."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.items: list[tuple[str, str]] = []

    def add(self, where: str, reason: str) -> None:
        self.items.append((where, reason))

    def take(self, check: Any) -> Any:
        """``check()``, or None with its problem recorded."""
        try:
            return check()
        except ScenarioError as exc:
            self.items.append((exc.field, exc.reason))
            self.items.extend(exc.more)
            return None

    def mapping(self, where: str, value: Any, keys: Mapping[str, bool]) -> dict[str, Any]:
        """The mapping with every unknown and missing key recorded ({} if not a mapping)."""
        if not isinstance(value, dict):
            what = 'must be a mapping' if where else 'the top level must be a mapping'
            self.add(where, f'{what}, got {_type(value)}')
            return {}
        for key in sorted(str(k) for k in value if k not in keys):
            self.add(_join(where, key), f'unknown key (allowed: {", ".join(keys)})')
        for key, required in keys.items():
            if required and key not in value:
                self.add(_join(where, key), 'required key is missing')
        return {k: v for k, v in value.items() if k in keys}

    def raise_if_any(self) -> None:
        if self.items:
            (field, reason), *more = self.items
            raise ScenarioError(self.source, field, reason, more)


def _dim(source: str, value: Any) -> int:
    dim = _integer(source, 'dim', value)
    if dim not in (2, 3):
        raise ScenarioError(source, 'dim', f'must be 2 or 3, got {dim}')
    return dim


def _delay_steps(source: str, value: Any) -> int:
    steps = _integer(source, 'control.relay_delay_steps', value)
    if steps < 0:
        raise ScenarioError(source, 'control.relay_delay_steps',
                            f'must be non-negative, got {steps}')
    return steps


def _slaves(found: _Problems, value: Any, dim: int | None):
    """(masses, positions array or None, velocities, count, models); slaves[k] is slave k
    (1-based). ``masses`` holds NaN for a slave that is not a point mass; ``models`` is () when
    every slave is a point mass (so today's scenarios build exactly what they did)."""
    if not isinstance(value, list) or len(value) < 2:
        if value is not None:
            found.add('slaves', 'must be a list of at least 2 slaves')
        return [], None, [], 0, ()
    source = found.source
    masses, positions, velocities, models, complete = [], [], [], [], True
    for k, entry in enumerate(value, start=1):
        where = f'slaves[{k}]'
        name = entry.get('model', DEFAULT_MODEL) if isinstance(entry, dict) else DEFAULT_MODEL
        spec = MODELS.get(name) if isinstance(name, str) else None
        if spec is None:
            found.add(f'{where}.model', f'unknown model {name!r} (registered: '
                      f'{", ".join(MODELS)})')
            spec = MODELS[DEFAULT_MODEL]
            complete = False
        slave = found.mapping(where, entry, {**COMMON_SLAVE_KEYS, **spec.keys})
        model = None
        if dim and all(key in slave for key, required in spec.keys.items() if required):
            model = spec.parse(slave, dim, EntryCheck(found, where))
        position = found.take(lambda: _vector(source, f'{where}.position', slave['position'],
                                              dim)) if 'position' in slave and dim else None
        velocity = found.take(lambda: _vector(source, f'{where}.velocity',
                                              slave.get('velocity', [0.0] * dim), dim)) \
            if dim else None
        complete = complete and None not in (model, position, velocity)
        masses.append(model.mass if model is not None and model.is_point_mass else math.nan)
        models.append(model)
        if model is not None and position is not None:  # e.g. a unicycle's look-ahead point
            position = [float(v) for v in model.law_position(np.array(position))]
        positions.append(position)
        velocities.append(velocity)
    every_point_mass = all(m is not None and m.rebuilt_from_mass for m in models)
    return masses, (np.array(positions) if complete else None), velocities, len(value), \
        (() if every_point_mass or not complete else tuple(models))


class EntryCheck:
    """Validation helpers a model's ``parse`` uses on its slave entry: each returns the checked
    value, or None with the problem recorded under ``slaves[k].<field>``."""

    def __init__(self, found: _Problems, where: str) -> None:
        self.found, self.where = found, where

    def add(self, key: str, reason: str) -> None:
        self.found.add(_join(self.where, key), reason)

    def positive(self, key: str, value: Any) -> float | None:
        return self.found.take(lambda: _positive(self.found.source, _join(self.where, key),
                                                 value))

    def non_negative(self, key: str, value: Any) -> float | None:
        return self.found.take(lambda: _non_negative(self.found.source,
                                                     _join(self.where, key), value))

    def mapping(self, key: str, value: Any, keys: Mapping[str, bool]) -> dict[str, Any]:
        return self.found.mapping(_join(self.where, key), value, keys)


def _type(value: Any) -> str:
    return type(value).__name__


def _mapping(source: str, where: str, value: Any, keys: Mapping[str, bool]) -> dict[str, Any]:
    if not isinstance(value, dict):
        what = 'must be a mapping' if where else 'the top level must be a mapping'
        raise ScenarioError(source, where, f'{what}, got {_type(value)}')
    found = _Problems(source)
    found.mapping(where, value, keys)  # every unknown and missing key, at once
    found.raise_if_any()
    return value


def _join(where: str, key: str) -> str:
    return f'{where}.{key}' if where else key


def _number(source: str, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(source, where, f'must be a number, got {_type(value)} {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise ScenarioError(source, where, f'must be finite, got {value!r}')
    return number


def _positive(source: str, where: str, value: Any) -> float:
    number = _number(source, where, value)
    if number <= 0.0:
        raise ScenarioError(source, where, f'must be positive, got {number:g}')
    return number


def _non_negative(source: str, where: str, value: Any) -> float:
    number = _number(source, where, value)
    if number < 0.0:
        raise ScenarioError(source, where, f'must be non-negative, got {number:g}')
    return number


def _integer(source: str, where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(source, where, f'must be an integer, got {_type(value)} {value!r}')
    return value


def _vector(source: str, where: str, value: Any, dim: int) -> list[float]:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(source, where, f'must be a list of {dim} numbers, got {_type(value)}')
    if len(value) != dim:
        raise ScenarioError(source, where,
                            f'expected {dim} numbers (dim: {dim}), got {len(value)}')
    return [_number(source, f'{where}.{axis}', v) for axis, v in zip('xyz', value)]


def _tree_edges(source: str, value: Any, n_slaves: int) -> list[tuple[int, int]]:
    """The 0-based edges of ``tree``: every malformed pair or unknown id reported at once
    (whether they form a spanning tree is ``graph.spanning_tree_problems``)."""
    if not isinstance(value, list):
        raise ScenarioError(source, 'tree', f'must be a list of [i, j] pairs, got {_type(value)}')
    found = _Problems(source)
    edges = []
    for k, pair in enumerate(value, start=1):
        where = f'tree[{k}]'
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            found.add(where, f'must be a pair [i, j], got {pair!r}')
            continue
        ids = [found.take(lambda m=m, v=v: _integer(source, f'{where}[{m}]', v))
               for m, v in enumerate(pair, start=1)]
        if None in ids:
            continue
        unknown = [i for i in ids if not 1 <= i <= n_slaves]
        for slave_id in unknown:
            found.add(where, f'unknown slave id {slave_id} (ids are 1..{n_slaves})')
        if not unknown:
            edges.append((ids[0] - 1, ids[1] - 1))
    found.raise_if_any()
    return edges


def _profile(source: str, value: Any, dim: int, f_bar: float) -> tuple[ForceSegment, ...]:
    if not isinstance(value, list) or not value:
        raise ScenarioError(source, 'operator.profile', 'must be a non-empty list of segments')
    segments, previous = [], 0.0
    for k, entry in enumerate(value, start=1):
        where = f'operator.profile[{k}]'
        segment = _mapping(source, where, entry, SEGMENT_KEYS)
        until = _positive(source, f'{where}.until', segment['until'])
        if until <= previous:
            raise ScenarioError(source, f'{where}.until',
                                f'must be later than the previous segment end {previous:g}')
        force = np.array(_vector(source, f'{where}.force', segment['force'], dim))
        magnitude = float(np.linalg.norm(force))
        if magnitude > f_bar * (1.0 + 1e-12):
            raise ScenarioError(source, f'{where}.force',
                                f'|f| = {magnitude:g} exceeds f_bar = {f_bar:g} (Assumption 2)')
        segments.append(ForceSegment(until, force))
        previous = until
    return tuple(segments)


def _design(source: str, value: Any, n_slaves: int) -> str | dict[str, Any]:
    where = 'control.design'
    if value == 'auto':
        return 'auto'
    if isinstance(value, str):
        raise ScenarioError(source, where, f'must be "auto" or a mapping, got {value!r}')
    params = _mapping(source, where, value, {k: k in REQUIRED_DESIGN_KEYS for k in DESIGN_KEYS})
    checked: dict[str, Any] = {}
    for key, raw in params.items():
        field_name = f'{where}.{key}'
        non_negative = key in ('K_margin', 'D_extra')
        check = _non_negative if non_negative else _positive
        if key in PER_SLAVE_KEYS and isinstance(raw, (list, tuple)):
            if len(raw) != n_slaves:
                raise ScenarioError(source, field_name,
                                    f'expected a scalar or {n_slaves} values (one per slave), '
                                    f'got {len(raw)}')
            checked[key] = [check(source, f'{field_name}[{k}]', v)
                            for k, v in enumerate(raw, start=1)]
        else:
            checked[key] = check(source, field_name, raw)
    if 'q_fraction' in checked and not checked['q_fraction'] < 1.0:
        raise ScenarioError(source, f'{where}.q_fraction',
                            f'must be in (0, 1), got {checked["q_fraction"]:g}')
    return checked


def per_slave(value: float | Sequence[float], n_slaves: int) -> np.ndarray:
    """Broadcast a scalar-or-list design parameter to one value per slave."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n_slaves,)).copy()

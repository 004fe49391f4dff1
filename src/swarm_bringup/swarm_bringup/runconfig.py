"""The run configuration: what one ``experiment`` run is, built and validated once from the
command line and the scenario, and never changed afterwards."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import sys
from types import MappingProxyType
from typing import Mapping

from swarm_ros_common import installed_config
from swarm_teleop_core import topics
from swarm_teleop_core.anytime import DEFAULT_BUDGET
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.scenario import load_scenario, Scenario
from swarm_teleop_core.validation import Lateness, realtime_timing

from .drive import BRIDGE_MODES, INPUT_TOPICS
from .hosts import default_host_map, load_host_map


class UsageError(ValueError):
    """Options that do not go together (argparse reports it as a usage error)."""


def default_slaves_per_process(n_slaves: int, cores: int | None = None) -> int:
    """Slaves per process when not given: one process per core for the slaves (fewer
    processes, participants and wake-ups than one per slave; see docs/large_swarms.md)."""
    cores = cores or os.cpu_count() or 1
    return max(1, -(-n_slaves // cores))


def usage_problem(args: argparse.Namespace) -> str | None:
    """The first combination of options that does not go together, or None."""
    if args.drive and args.mode == 'lockstep':
        return ('--drive runs in realtime (an operator drives in wall-clock time); leave '
                '--mode out or give --mode realtime')
    if not args.speed > 0:
        return '--speed must be positive'
    budget = getattr(args, 'budget', DEFAULT_BUDGET)
    if not (math.isfinite(budget) and budget > 0):
        return f'--budget must be a positive number of seconds, got {budget:g}'
    if args.drive and args.hosts:
        return '--drive cannot be combined with --hosts yet'
    if args.hosts is not None and args.hosts < 2:
        return '--hosts must be >= 2 (host 0 runs the world, the others the slaves)'
    if args.host_map and not args.hosts:
        return '--host-map needs --hosts K'
    if args.hosts and args.live is not None:
        return ("--live cannot be combined with --hosts: the view would be served inside "
                "host 0's namespace, out of this machine's reach")
    if args.slaves_per_process is not None and args.slaves_per_process < 1:
        return '--slaves-per-process must be >= 1'
    if args.monitor_every < 1:
        return '--monitor-every must be >= 1'
    if args.live is not None and not 0 <= args.live <= 65535:
        return '--live: the port must be in 0..65535'
    try:
        topics.namespace(args.namespace)
    except ValueError as exc:
        return f'--namespace: not a ROS namespace: {exc}'
    return None


@dataclass(frozen=True)
class RunConfig:
    """One run, every default resolved: the options (named as on the command line), the
    scenario as the options change it, the placement of the slaves on hosts and the domain.

    Build it with ``from_args`` (which validates); it is frozen, ``placement`` read-only."""

    scenario_file: str  # the scenario as given, or the installed one it names
    scenario: Scenario  # with --duration and the relay delay to design for
    out: Path
    mode: str  # clock mode: lockstep, or realtime
    domain_id: int
    slaves_per_process: int
    # host -> the 1-based ids of the slaves it runs (host 0 alone without --hosts)
    placement: Mapping[int, tuple[int, ...]]
    overwrite: bool = False
    controller: str = 'tree_connectivity'
    drive: str | None = None
    keys: str = 'wasd'
    speed: float = 0.5
    force: bool = False
    duration: float | None = None
    timeout: float | None = None
    no_plots: bool = False
    relay_drop: float = 0.0
    relay_delay: int | None = None
    design_relay_delay: int | None = None
    fault_seed: int = 0
    executor: str = 'events'
    rt_priority: int = 0
    monitor_every: int = 1
    on_overload: str = 'slow'
    live: int | None = None
    tolerate_slave_death: bool = False
    hosts: int | None = None
    host_map: str | None = None
    namespace: str = '/'  # the swarm namespace every node and topic is placed under
    budget: float = DEFAULT_BUDGET  # wall seconds the design search may take (--budget)
    command: tuple[str, ...] = field(default=(), compare=False)  # the command line, for the bag

    def __post_init__(self) -> None:
        frozen = {int(host): tuple(ids) for host, ids in self.placement.items()}
        object.__setattr__(self, 'placement', MappingProxyType(frozen))

    @classmethod
    def from_args(cls, args: argparse.Namespace,
                  environ: Mapping[str, str] | None = None) -> RunConfig:
        """Validate the parsed options (``UsageError``), then read the scenario and the host
        map (``SwarmTeleopError``, naming the file, field and reason)."""
        problem = usage_problem(args)
        if problem is not None:
            raise UsageError(problem)
        environ = os.environ if environ is None else environ
        mode = args.mode or ('realtime' if args.drive else 'lockstep')
        scenario_file = installed_config(args.scenario)
        scenario = _scenario(scenario_file, args.duration, args.relay_delay,
                             args.design_relay_delay)
        hosts: int | None = args.hosts
        if not hosts:
            placement = {0: list(range(1, scenario.n_slaves + 1))}
        elif args.host_map:
            placement = load_host_map(args.host_map, scenario.n_slaves, hosts)
        else:
            placement = default_host_map(scenario.n_slaves, hosts)
        domain_id = args.domain_id if args.domain_id is not None else \
            int(environ.get('ROS_DOMAIN_ID', str(1 + os.getpid() % 100)))
        return cls(scenario_file=scenario_file, scenario=scenario, out=Path(args.out),
                   mode=mode, domain_id=domain_id,
                   slaves_per_process=args.slaves_per_process or
                   default_slaves_per_process(scenario.n_slaves),
                   placement={h: tuple(ids) for h, ids in placement.items()},
                   overwrite=args.overwrite, controller=args.controller, drive=args.drive,
                   keys=args.keys, speed=args.speed, force=args.force, duration=args.duration,
                   timeout=args.timeout, no_plots=args.no_plots, relay_drop=args.relay_drop,
                   relay_delay=args.relay_delay, design_relay_delay=args.design_relay_delay,
                   fault_seed=args.fault_seed, executor=args.executor,
                   rt_priority=args.rt_priority, monitor_every=args.monitor_every,
                   on_overload=args.on_overload, live=args.live,
                   tolerate_slave_death=args.tolerate_slave_death, hosts=hosts,
                   host_map=args.host_map, namespace=topics.namespace(args.namespace),
                   budget=getattr(args, 'budget', DEFAULT_BUDGET),
                   command=tuple(sys.argv))

    @property
    def compute_delay_steps(self) -> int:
        """Periods by which every force is late: in realtime what the measured latency gives
        (``validation.realtime_timing``: 0 at h = 20 ms), none in lockstep."""
        return self.timing[0]

    @property
    def lateness(self) -> Lateness | None:
        """Intermittent lateness the design must cover: realtime only."""
        return self.timing[1]

    @property
    def timing(self) -> tuple[int, Lateness | None]:
        """(compute delay, intermittent lateness) the design is made for."""
        if self.mode != 'realtime':
            return 0, None
        return realtime_timing(self.scenario.period)

    @property
    def covered_lateness_steps(self) -> int:
        """Periods a force may be late within the design (the world's pacer acts beyond)."""
        return self.compute_delay_steps + int(self.lateness is not None)

    @property
    def input_mode(self) -> str:
        """The master bridge's mode: the scenario's force profile, or the driving device's."""
        return BRIDGE_MODES[self.drive] if self.drive else 'profile'

    @property
    def input_topic(self) -> str:
        """The topic the driving device publishes, resolved in the swarm namespace ('' without
        --drive)."""
        return topics.resolve(self.namespace, INPUT_TOPICS[self.drive]) if self.drive else ''

    @property
    def ros_arguments(self) -> tuple[str, ...]:
        """What places a node in the swarm namespace (after ``--ros-args``): none in the root."""
        return tuple(topics.namespace_arguments(self.namespace))

    @property
    def world_duration(self) -> float:
        """The world's duration: a driven session without ``--duration`` never ends by itself
        (0); otherwise the scenario's, or ``--duration``."""
        if self.drive and self.duration is None:
            return 0.0
        if self.duration is not None:
            return float(self.duration)
        return float(self.scenario.duration)

    @property
    def time_limit(self) -> float:
        """Wall seconds the run may take: --timeout, or 60 + 30 x duration (none for an
        open-ended session)."""
        duration = self.world_duration
        return self.timeout or (math.inf if duration == 0 else 60.0 + 30.0 * duration)

    @property
    def relay_delay_steps(self) -> int:
        """Periods by which relayed poses are made late (fault injection)."""
        return self.relay_delay or 0

    @property
    def node_scenario_file(self) -> Path:
        """The scenario the nodes read: the copy in the output folder."""
        return self.out / 'scenario.yaml'

    @property
    def design_file(self) -> Path:
        """The design the nodes read."""
        return self.out / 'design.json'

    @property
    def log_dir(self) -> Path:
        return self.out / 'logs'


def _scenario(path: str, duration: float | None, relay_delay: int | None,
              design_relay_delay: int | None) -> Scenario:
    """The scenario as the flags change it: duration, and the relay delay to design for."""
    scenario = load_scenario(path)
    if duration is not None:
        if not duration > 0:
            raise SwarmTeleopError(f'--duration must be positive, got {duration:g}')
        scenario = scenario.with_duration(duration)
    design_delay = design_relay_delay if design_relay_delay is not None else \
        relay_delay if relay_delay is not None else scenario.relay_delay_steps
    return scenario.with_relay_delay(design_delay)

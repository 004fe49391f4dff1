"""The run configuration: what one ``experiment`` run is, built and validated once from the
command line and the scenario, and never changed afterwards."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
import math
import os
from pathlib import Path
import sys
import time
from types import MappingProxyType
from typing import Mapping

from swarm_ros_common import installed_config
from swarm_teleop_core import topics
from swarm_teleop_core.anytime import DEFAULT_BUDGET
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.safety import MAX_STALE_FRAMES
from swarm_teleop_core.scenario import load_scenario, Scenario
from swarm_teleop_core.emulation import DiffDriveParams, MocapParams
from swarm_teleop_core.validation import covered_latency, expected_real_time_factor, \
    input_delay_periods, Lateness, MEASURED_LATENCY_P99, realtime_timing

from .drive import BRIDGE_MODES, INPUT_TOPICS
from . import latency_cache
from .hosts import default_host_map, host_address, load_host_map
from .middleware import check_rmw, FASTDDS, find_server_tool, Middleware, server_address, \
    ServerAddress, ServerTool


class UsageError(ValueError):
    """Options that do not go together (argparse reports it as a usage error)."""


def default_slaves_per_process(n_slaves: int, cores: int | None = None) -> int:
    """Slaves per process when not given: one process per core for the slaves (fewer
    processes, participants and wake-ups than one per slave; see docs/large_swarms.md)."""
    cores = cores or os.cpu_count() or 1
    return max(1, -(-n_slaves // cores))


PLANTS = ('sim', 'emulated', 'robots')
MOCAP_RATE = 100.0  # frames per second of the motion capture (the emulator's, vrpn_mocap's)


def usage_problem(args: argparse.Namespace) -> str | None:
    """The first combination of options that does not go together, or None."""
    plant = getattr(args, 'plant', 'sim')
    if plant != 'sim' and args.mode == 'lockstep':
        return f'--plant {plant} runs in realtime (robots do not wait); leave --mode out'
    if plant != 'sim' and args.hosts:
        return f'--plant {plant} cannot be combined with --hosts yet'
    if plant == 'robots' and not getattr(args, 'robots', None):
        return '--plant robots needs --robots FILE (slave ids to bodies and topics)'
    if getattr(args, 'robots', None) and plant != 'robots':
        return '--robots FILE goes with --plant robots'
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
    if args.discovery == 'server' and args.rmw != FASTDDS:
        return (f'--discovery server is a Fast DDS discovery server: it needs --rmw {FASTDDS} '
                f'({args.rmw} discovers by its own means)')
    if args.discovery_server and args.discovery != 'server':
        return '--discovery-server needs --discovery server'
    if args.no_multicast and not args.hosts:
        return '--no-multicast needs --hosts K (it is a property of the emulated network)'
    if not args.startup_timeout > 0:
        return '--startup-timeout must be positive'
    latency = getattr(args, 'latency', None)
    if latency is not None and not (math.isfinite(latency) and latency >= 0):
        return f'--latency must be a non-negative number of seconds, got {latency:g}'
    calibrate = getattr(args, 'calibrate', 0.0)
    if not (math.isfinite(calibrate) and calibrate >= 0):
        return f'--calibrate must be a non-negative number of seconds, got {calibrate:g}'
    if (calibrate or latency is not None) and mode_of(args) != 'realtime':
        return '--latency and --calibrate are for realtime runs (lockstep waits for every force)'
    if calibrate and latency is not None:
        return '--calibrate measures the latency that --latency declares: give one of them'
    return None


def mode_of(args: argparse.Namespace) -> str:
    """The clock mode the options give: --mode, else realtime when driven or on a plant."""
    plant = getattr(args, 'plant', 'sim')
    return args.mode or ('realtime' if args.drive or plant != 'sim' else 'lockstep')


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
    safety: bool = True  # the safety watchdog runs (``--no-safety``: not)
    hosts: int | None = None
    host_map: str | None = None
    namespace: str = '/'  # the swarm namespace every node and topic is placed under
    rmw: str = FASTDDS  # RMW_IMPLEMENTATION of every process
    discovery: str = 'simple'  # Fast DDS discovery: simple, or server
    discovery_server: ServerAddress | None = None  # where the run's server listens
    server_tool: ServerTool | None = None  # the server executable, found when needed
    multicast: bool = True  # --hosts: whether the emulated network forwards multicast
    startup_timeout: float = 120.0  # wall seconds until everything must be matched
    plant: str = 'sim'  # sim | emulated | robots
    robots: str | None = None  # the robots file of --plant robots
    clock_epoch_ns: int = 0  # t = 0 of a non-simulated run (system clock)
    hardware_faults: str = ''  # --plant emulated: faults injected into the emulated hardware
    margin_stop: float | None = None  # --margin-stop: the watchdog's stop margin (fraction of r)
    stale_frames: int | None = None  # --stale-frames: the bridges' fast stop (None: per plant)
    budget: float = DEFAULT_BUDGET  # wall seconds the design search may take (--budget)
    latency: float | None = None  # --latency: the pose -> force p99 declared [s]
    calibrate: float = 0.0  # --calibrate: seconds of a calibration run first (0: none)
    on_latency: str = 'warn'  # --on-latency: warn, or fail when the run exceeded the design
    # the layout's pose -> force latency as measured by earlier runs (latency_cache)
    measured_latency: latency_cache.Measured | None = None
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
        plant = getattr(args, 'plant', 'sim')
        mode = mode_of(args)
        scenario_file = installed_config(args.scenario)
        scenario = _scenario(scenario_file, args.duration, args.relay_delay,
                             args.design_relay_delay)
        robots = getattr(args, 'robots', None)
        if plant == 'robots' and robots:
            from swarm_teleop_core.robots import load_robots
            load_robots(robots, scenario)  # every problem at once, before anything starts
        faults = getattr(args, 'hardware_faults', '') or ''
        if faults:
            from swarm_teleop_core.emulation import parse_faults
            if plant != 'emulated':
                raise UsageError('--hardware-faults: only with --plant emulated')
            try:
                parse_faults(faults, scenario.n_slaves)
            except ValueError as exc:
                raise UsageError(f'--hardware-faults: {exc}') from None
        margin_stop = getattr(args, 'margin_stop', None)
        if margin_stop is not None and not 0.0 <= margin_stop < 1.0:
            raise UsageError(f'--margin-stop: must be in [0, 1) (a fraction of r), got '
                             f'{margin_stop:g}')
        stale_frames = getattr(args, 'stale_frames', None)
        if stale_frames is not None:
            if plant == 'sim':
                raise UsageError('--stale-frames: only with --plant emulated or robots (the '
                                 'robot bridges judge the motion-capture frames)')
            if not 0 <= stale_frames <= MAX_STALE_FRAMES:
                raise UsageError(f'--stale-frames: must be in [0, {MAX_STALE_FRAMES}], got '
                                 f'{stale_frames}')
        if plant == 'emulated' and not all(m.name == 'unicycle' for m in scenario.slave_models):
            raise SwarmTeleopError(f'{scenario_file}: --plant emulated emulates '
                                   'differential-drive robots: every slave must be model: '
                                   'unicycle')
        hosts: int | None = args.hosts
        if not hosts:
            placement = {0: list(range(1, scenario.n_slaves + 1))}
        elif args.host_map:
            placement = load_host_map(args.host_map, scenario.n_slaves, hosts)
        else:
            placement = default_host_map(scenario.n_slaves, hosts)
        domain_id = args.domain_id if args.domain_id is not None else \
            int(environ.get('ROS_DOMAIN_ID', str(1 + os.getpid() % 100)))
        check_rmw(args.rmw)
        server, tool = None, None
        if args.discovery == 'server':
            try:
                server = server_address(args.discovery_server, domain_id,
                                        host_address(domain_id, 0) if hosts else None)
            except ValueError as exc:
                raise UsageError(f'--discovery-server: {exc}') from None
            tool = find_server_tool()
        config = cls(scenario_file=scenario_file, scenario=scenario, out=Path(args.out),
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
                     tolerate_slave_death=args.tolerate_slave_death,
                     safety=not args.no_safety, hosts=hosts,
                     host_map=args.host_map, namespace=topics.namespace(args.namespace),
                     rmw=args.rmw, discovery=args.discovery, discovery_server=server,
                     server_tool=tool, multicast=not args.no_multicast,
                     startup_timeout=args.startup_timeout, plant=plant, robots=robots,
                     clock_epoch_ns=time.time_ns() if plant != 'sim' else 0,
                     hardware_faults=faults, margin_stop=margin_stop,
                     stale_frames=stale_frames,
                     budget=getattr(args, 'budget', DEFAULT_BUDGET),
                     latency=getattr(args, 'latency', None),
                     calibrate=getattr(args, 'calibrate', 0.0),
                     on_latency=getattr(args, 'on_latency', 'warn'), command=tuple(sys.argv))
        return config.with_measured_latency()

    def with_measured_latency(self) -> RunConfig:
        """This configuration with its layout's latency as the cache holds it now."""
        if self.mode != 'realtime':
            return self
        return replace(self, measured_latency=latency_cache.measured(self.latency_layout))

    @property
    def latency_layout(self) -> dict[str, object]:
        """What the measured latency depends on (``latency_cache.layout_of``)."""
        return latency_cache.layout_of(self.scenario.n_slaves, self.scenario.period,
                                       self.slaves_per_process, self.placement, self.rmw,
                                       self.executor, self.plant)

    @property
    def design_latency(self) -> dict[str, object]:
        """The pose -> force latency the design covers [s], and where it comes from:
        ``declared`` (--latency), ``measured`` (this layout's recent runs on this host) or
        ``assumed`` (not measured yet: the constant measured once at N = 24). A declared or
        measured p99 is covered with ``validation.covered_latency``'s margin."""
        if self.latency is not None:
            return {'source': 'declared', 'p99_s': self.latency,
                    'covered_s': covered_latency(self.latency), 'runs': 0}
        if self.measured_latency is not None:
            m = self.measured_latency
            return {'source': 'measured', 'p99_s': m.p99, 'covered_s': covered_latency(m.p99),
                    'runs': m.runs}
        return {'source': 'assumed', 'p99_s': MEASURED_LATENCY_P99,
                'covered_s': MEASURED_LATENCY_P99, 'runs': 0}

    @property
    def input_delay_parts(self) -> dict[str, float]:
        """On a plant that does not wait, the path's parts [s] (docs/robots.md, "Delay"):
        the motion capture's own latency (emulator parameter, robots file ``mocap_latency``),
        a frame and a bridge period of sampling (the bridge sends the newest pose at its tick),
        the command (the bridge's next tick after the force came: the covered pose -> force
        latency rounded up to periods) and the robot's response (the emulator's wheel time
        constant, robots file ``response_time``). Empty for the simulator. The emulator's wheel
        response is not covered (``uncovered_delay_parts``)."""
        if self.plant == 'sim':
            return {}
        h = self.scenario.period
        covered = float(self.design_latency['covered_s'])  # type: ignore[arg-type]
        if self.plant == 'emulated':
            mocap, response = MocapParams().latency, 0.0
        else:
            from swarm_teleop_core.robots import load_robots
            robots = load_robots(self.robots or '', self.scenario).values()
            mocap = max(r.mocap_latency for r in robots)
            response = max(r.response_time for r in robots)
        return {'motion_capture': mocap, 'sampling': 1.0 / MOCAP_RATE + h,
                'command': h * max(1, math.ceil(covered / h - 1e-9)), 'response': response}

    @property
    def expected_real_time_factor(self) -> float:
        """Simulated realtime: the real-time factor to expect at the covered latency (the
        pacer slows the world until the forces are in time; 1 while it is under h)."""
        if self.mode != 'realtime' or self.plant != 'sim':
            return 1.0
        covered = float(self.design_latency['covered_s'])  # type: ignore[arg-type]
        return expected_real_time_factor(self.scenario.period, covered)

    @property
    def uncovered_delay_parts(self) -> dict[str, float]:
        """What the path has that the design does not cover [s]: the emulated wheels'
        first-order response (as an equivalent delay it would leave the unicycle scenario with
        no design: docs/robots.md, "Delay")."""
        if self.plant == 'emulated':
            return {'wheel_time_constant': DiffDriveParams().time_constant}
        return {}

    @property
    def middleware(self) -> Middleware:
        """The middleware settings every process's environment is made from."""
        addresses = tuple(host_address(self.domain_id, k) for k in range(self.hosts or 0))
        return Middleware(self.rmw, self.discovery, self.domain_id, self.hosts,
                          self.discovery_server, addresses)

    @property
    def compute_delay_steps(self) -> float:
        """Periods by which every force is late (``timing``): none in lockstep and in the
        simulator, the fractional input delay on a plant."""
        return self.timing[0]

    @property
    def lateness(self) -> Lateness | None:
        """Intermittent lateness the design must cover: realtime only."""
        return self.timing[1]

    @property
    def timing(self) -> tuple[float, Lateness | None]:
        """(compute delay [periods], intermittent lateness) the design is made for: in the
        simulator none (``validation.realtime_timing``: the pacer keeps the forces in time;
        the covered latency gives ``expected_real_time_factor``); on a plant that does not
        wait the whole path is an input delay, fractional (``input_delay_parts`` over h, not
        rounded)."""
        if self.mode != 'realtime':
            return 0, None
        covered = float(self.design_latency['covered_s'])  # type: ignore[arg-type]
        compute, lateness = realtime_timing(self.scenario.period, covered)
        if self.plant == 'sim':
            return compute, lateness
        return input_delay_periods(self.scenario.period,
                                   *self.input_delay_parts.values()), lateness

    @property
    def covered_lateness_steps(self) -> int:
        """Periods a force may be late within the design (the world's pacer acts beyond)."""
        return math.ceil(self.compute_delay_steps - 1e-9) + int(self.lateness is not None)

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

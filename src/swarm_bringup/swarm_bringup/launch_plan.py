"""The launch plan: which processes a run starts, with which parameters, on which host, and
which slaves each one holds; a pure function of the ``RunConfig`` (no process is started)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Mapping

from swarm_teleop_core import topics

from .middleware import config_file, CYCLONE_CONFIG, ZENOH
from .processes import dds_profiles, realtime_prefix, slave_process_name, split_evenly
from .runconfig import RunConfig

RECORDER = 'experiment (recorder)'  # the runner itself: records, and is no started process
# The watchdog's rules count the states' own stamps (sim time, or the run clock of robots),
# so a loaded machine that slows every state alike is no fault. The plant's silence counts on
# the wall clock: 5 s for a simulator (a lockstep world re-sends its step every 0.2 s while
# it waits), 1 s for emulated robots, the default 0.25 s for robots; emulated robots may lag
# each other on a machine that also runs the emulator (one robot's state missed up to 4
# periods while the others' came, with both cores busy: poses overdue after 0.06 s and
# stale 3 frames of the others later, so up to 5 missed periods pass; first poses 2 s after
# the first; commands 1 s; docs/safety.md). On robots the bridges hold still until the
# watchdog reports, and it reports once every pose and a link table came.
# sim: 2 s of commands: a lockstep world waits for them, so only a reader that misses
# them trips the rule (a three-host run's watchdog once missed every slave's for 0.5 s)
PLANT_SAFETY = {'sim': {'time_base': 'stamp', 'command_timeout': 2.0, 'plant_timeout': 5.0},
                'emulated': {'time_base': 'stamp', 'pose_timeout': 0.06, 'pose_startup': 2.0,
                             'command_timeout': 1.0, 'plant_timeout': 1.0,
                             'silent_until_inputs': True},
                'robots': {'time_base': 'stamp', 'silent_until_inputs': True}}
# the robot bridges' fast stop (FrameWatch): frames a robot may miss that the others got.
# Emulated: 5, since the emulator drops 2 % of the frames independently, and 3 in a row of
# one of 4 robots at 100 Hz come every 5 minutes (5 in a row: every 9 days); robots: the
# bridge's default, 3 (docs/safety.md)
PLANT_STALE_FRAMES = {'emulated': 5, 'robots': 3}
DISCOVERY_SERVER = 'discovery_server'  # --discovery server: the Fast DDS discovery server
NETWORK = 'swarm_network'  # the network of a non-simulated plant (owns the run clock)


@dataclass(frozen=True)
class ProcessSpec:
    """One process to start: ``<package>/<executable> [arguments] --ros-args -p ...``."""

    name: str  # its log file and its name in messages and metrics (readable, not parsed)
    package: str
    executable: str
    parameters: Mapping[str, Any]
    arguments: tuple[str, ...] = ()
    host: int = 0
    prefix: tuple[str, ...] = ()  # e.g. ``chrt --fifo P``
    env: Mapping[str, str] = field(default_factory=dict)  # set over the runner's environment
    slaves: tuple[int, ...] = ()  # the 1-based ids of the slaves it runs
    ros_arguments: tuple[str, ...] = ()  # after the parameters: the swarm namespace's remaps
    command: tuple[str, ...] = ()  # a program that is no ROS package's executable (run as is)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'parameters', MappingProxyType(dict(self.parameters)))
        object.__setattr__(self, 'env', MappingProxyType(dict(self.env)))


@dataclass(frozen=True)
class LaunchPlan:
    """The processes of one run, in start order."""

    processes: tuple[ProcessSpec, ...]

    def __getitem__(self, name: str) -> ProcessSpec:
        for spec in self.processes:
            if spec.name == name:
                return spec
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.processes)

    @property
    def slave_processes(self) -> tuple[ProcessSpec, ...]:
        return tuple(spec for spec in self.processes if spec.slaves)

    def slaves_of(self) -> dict[str, tuple[int, ...]]:
        """Process name -> the slaves it runs, for every process that runs slaves."""
        return {spec.name: spec.slaves for spec in self.slave_processes}

    @property
    def world(self) -> str:
        """The process that owns the run's clock and ends the run: the simulator, or the
        network of a non-simulated plant."""
        return 'world_sim' if 'world_sim' in self.names else NETWORK

    def names_by_host(self) -> dict[int, list[str]]:
        """Host -> the names of what runs there (host 0 also runs the recorder)."""
        names: dict[int, list[str]] = {0: [self.world, 'master_bridge', RECORDER]}
        if DISCOVERY_SERVER in self.names:
            names[0].append(DISCOVERY_SERVER)
        for spec in self.processes:
            if spec.name not in names[0]:
                names.setdefault(spec.host, []).append(spec.name)
        return names


def ros_variables(config: RunConfig, host: int) -> dict[str, str]:
    """The ROS variables a process of this run gets on ``host``: its domain, its middleware
    and discovery (``middleware.Middleware.variables``: on this machine, or over the
    emulated hosts' subnet with --hosts), with the configuration files the project ships."""
    return config.middleware.variables(host, profiles=dds_profiles(),
                                       cyclone_config=config_file(CYCLONE_CONFIG))


def middleware_processes(config: RunConfig) -> list[ProcessSpec]:
    """What the middleware needs running before the nodes: the Fast DDS discovery server
    (``--discovery server``, on host 0) or a Zenoh router on every host (``rmw_zenohd``)."""
    mw = config.middleware
    specs = []
    if config.discovery_server is not None and config.server_tool is not None:
        tool = config.server_tool
        specs.append(ProcessSpec(DISCOVERY_SERVER, 'fastrtps', 'fast-discovery-server', {},
                                 env={'ROS_DOMAIN_ID': str(config.domain_id),
                                      **tool.environment({})},
                                 command=tool.command(config.discovery_server)))
    if config.rmw == ZENOH:
        for host in range(config.hosts or 1):
            specs.append(ProcessSpec(f'zenoh_router_h{host}' if config.hosts else
                                     'zenoh_router', 'rmw_zenoh_cpp', 'rmw_zenohd', {},
                                     host=host, env={**ros_variables(config, host),
                                                     **mw.zenoh_router_variables(host)}))
    return specs


def launch_plan(config: RunConfig) -> LaunchPlan:
    """The world, the N slaves (one ``slave`` process each, or composed K per
    ``slave_group`` process), the master bridge and the safety watchdog, as separate processes
    (and the live view with --live); the world, the bridge and the watchdog on host 0, the
    slaves as ``config.placement`` says."""
    common = {'scenario_file': str(config.node_scenario_file)}
    executor = ('--executor', config.executor)
    # the control loop's processes (not the recorder, not the live view)
    rt = realtime_prefix(config.rt_priority)
    faults = {'relay_drop_probability': config.relay_drop,
              'relay_delay_steps': config.relay_delay_steps,
              'fault_seed': config.fault_seed}
    specs = middleware_processes(config)
    if config.plant != 'sim':
        specs += _robot_plant(config, common, executor, rt, faults)
    else:
        specs.append(_world_sim(config, common, executor, rt, faults))
    _slaves_and_bridge(config, common, executor, rt, specs)
    placed = config.ros_arguments  # every node in the swarm namespace (none in the root)
    return LaunchPlan(tuple(spec if spec.command or spec.package == 'rmw_zenoh_cpp' else
                            replace(spec, ros_arguments=placed) for spec in specs))


def _tracking_allowance(config: RunConfig) -> dict[str, float]:
    """The watchdog's tracking rule on robots: the smallest e_max (``tracking_error``) of
    the robots file's holonomic robots that declare one (their references are what the
    design keeps within r - 2 e_max); none declared: the rule stays off."""
    if config.plant != 'robots' or not config.robots:
        return {}
    from swarm_teleop_core.robots import load_robots
    allowances = [robot.tracking_error for robot in
                  load_robots(config.robots, config.scenario).values()
                  if robot.model != 'unicycle' and robot.tracking_error > 0]
    return {'tracking_error': min(allowances)} if allowances else {}


def _robot_plant(config: RunConfig, common: dict[str, Any], executor: tuple[str, ...],
                 rt: tuple[str, ...], faults: dict[str, Any]) -> list[ProcessSpec]:
    """A non-simulated plant: the network (relays, links, status, run clock), the robot
    bridges (all in one process) and, emulated, the robots and motion capture."""
    env = ros_variables(config, 0)
    epoch = {'clock_epoch_ns': config.clock_epoch_ns}
    ids = topics.format_slave_ids(list(range(1, config.scenario.n_slaves + 1)))
    specs = [ProcessSpec(
        NETWORK, 'world_sim_node', 'swarm_network',
        {**common, **epoch, 'duration': config.world_duration, 'exit_at_end': True,
         'wait_for_start_signal': True,
         'monitor_every': config.monitor_every, **faults}, executor, prefix=rt, env=env)]
    if config.plant == 'emulated':
        specs.append(ProcessSpec('robot_emulator', 'robot_emulator', 'robot_emulator',
                                 {**common, **epoch, 'seed': config.fault_seed,
                                  **({'faults': config.hardware_faults}
                                     if config.hardware_faults else {})}, executor,
                                 prefix=rt, env=env))
    bridge = {**common, **epoch, 'wait_for_watchdog': config.safety,
              # without a watchdog nothing could resume a stop the bridges raised
              'raise_estop': config.safety,
              'stale_frames': PLANT_STALE_FRAMES[config.plant] if config.stale_frames is None
              else config.stale_frames}
    if config.robots:
        bridge['robots_file'] = str(config.robots)
    specs.append(ProcessSpec('robot_bridge', 'robot_bridge', 'robot_bridge', bridge,
                             ('--slaves', ids, *executor), prefix=rt, env=env))
    return specs


def _world_sim(config: RunConfig, common: dict[str, Any], executor: tuple[str, ...],
               rt: tuple[str, ...], faults: dict[str, Any]) -> ProcessSpec:
    """The simulator: physics, relays, the clock."""
    return ProcessSpec(
        'world_sim', 'world_sim_node', 'world_sim',
        {**common, 'clock_mode': config.mode, 'duration': config.world_duration,
         'exit_at_end': True, 'min_subscribers': 2, 'wait_for_start_signal': True,
         # the runner gives up first, naming what was not discovered (--startup-timeout)
         'startup_timeout': config.startup_timeout + 10.0,
         'linger': 2.0, 'monitor_every': config.monitor_every,
         'on_overload': config.on_overload,
         'design_compute_delay_steps': config.covered_lateness_steps, **faults},
        executor, prefix=rt, env=ros_variables(config, 0))  # the recorder gets the first and
    # last step


def _slaves_and_bridge(config: RunConfig, common: dict[str, Any], executor: tuple[str, ...],
                       rt: tuple[str, ...], specs: list[ProcessSpec]) -> None:
    """The slaves, the master bridge and the live view, appended to ``specs``. No
    use_sim_time for the slaves: their time is their own state's stamp and they never read
    the node clock, so a /clock subscription each would be one more delivery and Python
    callback per slave and step (and N more readers of every /clock write)."""
    slave_params = {**common, 'design_file': str(config.design_file),
                    'controller': config.controller, 'clock_mode': config.mode,
                    'monitor_every': config.monitor_every,
                    # the world and the recorder; the recorder and the live view
                    'min_force_subscribers': 2,
                    'min_state_subscribers': 1 + (config.live is not None)}
    for host, ids in config.placement.items():
        for chunk in split_evenly(list(ids), config.slaves_per_process):
            env = ros_variables(config, host)
            if len(chunk) == 1:
                specs.append(ProcessSpec(
                    slave_process_name(chunk), 'swarm_slave_node', 'slave',
                    {**slave_params, 'slave_id': chunk[0]}, executor, host=host, prefix=rt,
                    env=env, slaves=tuple(chunk)))
            else:
                specs.append(ProcessSpec(
                    slave_process_name(chunk), 'swarm_slave_node', 'slave_group', slave_params,
                    ('--slaves', topics.format_slave_ids(chunk), *executor), host=host,
                    prefix=rt, env=env, slaves=tuple(chunk)))
    specs.append(ProcessSpec(
        'master_bridge', 'master_bridge_node', 'master_bridge',
        {**common, 'mode': config.input_mode, 'use_sim_time': True,
         'design_file': str(config.design_file),  # velocity tracking
         # robots: no force before the watchdog's word; not in sim, where a lockstep run's
         # first forces must not depend on how fast discovery was (bit-identical reruns)
         **({'wait_for_watchdog': True} if config.safety and config.plant != 'sim' else {}),
         # a plant's run clock counts from the nodes' start, a simulator's from the start
         **({'profile_from_start': True} if config.plant != 'sim' else {})}, executor,
        prefix=rt,
        env=ros_variables(config, 0)))
    if config.safety:
        margins = {} if config.margin_stop is None else {
            'margin_stop': config.margin_stop, 'margin_warn': max(0.1, config.margin_stop)}
        specs.append(ProcessSpec(
            'safety_watchdog', 'swarm_safety', 'safety_watchdog',
            {**common, **PLANT_SAFETY[config.plant], **_tracking_allowance(config),
             'duration': config.world_duration,
             # a plant's run clock counts from the nodes' start: its end from the start
             **({'duration_from_start': True} if config.plant != 'sim' else {}),
             'stop_on_slave_death': not config.tolerate_slave_death, **margins}, executor,
            prefix=rt,
            env=ros_variables(config, 0)))
    if config.live is not None:
        specs.append(ProcessSpec(
            'live_view', 'swarm_bringup', 'live_view',
            {**common, 'port': config.live, 'design_file': str(config.design_file)}, executor,
            env=ros_variables(config, 0)))

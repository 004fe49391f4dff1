"""The launch plan: which processes a run starts, with which parameters, on which host, and
which slaves each one holds; a pure function of the ``RunConfig`` (no process is started)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Mapping

from swarm_teleop_core import topics

from .hosts import host_environment
from .processes import realtime_prefix, slave_process_name, split_evenly
from .runconfig import RunConfig

RECORDER = 'experiment (recorder)'  # the runner itself: records, and is no started process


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

    def names_by_host(self) -> dict[int, list[str]]:
        """Host -> the names of what runs there (host 0 also runs the recorder)."""
        names: dict[int, list[str]] = {0: ['world_sim', 'master_bridge', RECORDER]}
        for spec in self.processes:
            if spec.name not in names[0]:
                names.setdefault(spec.host, []).append(spec.name)
        return names


def ros_variables(config: RunConfig, host: int) -> dict[str, str]:
    """The ROS variables a process of this run gets on ``host``: its domain, and discovery on
    this machine (or over the emulated hosts' subnet with --hosts)."""
    env = {'ROS_DOMAIN_ID': str(config.domain_id),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET' if config.hosts else 'LOCALHOST'}
    return host_environment(env) if host != 0 else env


def launch_plan(config: RunConfig) -> LaunchPlan:
    """The world, the N slaves (one ``slave`` process each, or composed K per
    ``slave_group`` process) and the master bridge, as separate processes (and the live view
    with --live); the world and the bridge on host 0, the slaves as ``config.placement``
    says."""
    common = {'scenario_file': str(config.node_scenario_file)}
    executor = ('--executor', config.executor)
    # the control loop's processes (not the recorder, not the live view)
    rt = realtime_prefix(config.rt_priority)
    faults = {'relay_drop_probability': config.relay_drop,
              'relay_delay_steps': config.relay_delay_steps,
              'fault_seed': config.fault_seed}
    specs = [ProcessSpec(
        'world_sim', 'world_sim_node', 'world_sim',
        {**common, 'clock_mode': config.mode, 'duration': config.world_duration,
         'exit_at_end': True, 'min_subscribers': 2, 'wait_for_start_signal': True,
         'linger': 2.0, 'monitor_every': config.monitor_every,
         'on_overload': config.on_overload,
         'design_compute_delay_steps': config.covered_lateness_steps, **faults},
        executor, prefix=rt, env=ros_variables(config, 0))]  # the recorder gets the first and
    # last step. No use_sim_time for the slaves: their time is their own state's stamp and
    # they never read the node clock, so a /clock subscription each would be one more
    # delivery and Python callback per slave and step (and N more readers of every /clock
    # write)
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
         'design_file': str(config.design_file)}, executor, prefix=rt,  # velocity tracking
        env=ros_variables(config, 0)))
    if config.live is not None:
        specs.append(ProcessSpec(
            'live_view', 'swarm_bringup', 'live_view',
            {**common, 'port': config.live, 'design_file': str(config.design_file)}, executor,
            env=ros_variables(config, 0)))
    placed = config.ros_arguments  # every process in the swarm namespace (none in the root)
    return LaunchPlan(tuple(replace(spec, ros_arguments=placed) for spec in specs))

"""``experiment SCENARIO.yaml --out DIR``: one multi-process run, recorded and analysed.

Starts the world simulator, one process per slave and the master bridge (the executables
``ros2 run`` starts), records every topic to ``DIR/run.mcap``, shows progress, stops everything
at the end, on Ctrl-C or when a node dies, and writes ``DIR/metrics.json`` and ``DIR/*.png``.

``--drive twist|joy|keyboard|wrench`` makes it an operator's session: realtime, the design
made for the realtime loop, the bridge listening to the device, open-ended until the operator
ends it (``q`` on the keyboard, Ctrl-C) unless ``--duration`` is given.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import math
import os
from pathlib import Path
import shutil
import signal
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import UInt32MultiArray
from swarm_ros_common import codec, EXECUTORS, installed_config, LATCHED_QOS, make_executor
from swarm_ros_common.ports import slave_ports
from swarm_teleop_core import topics
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.cli.common import friendly_errors
from swarm_teleop_core.controllers import CONTROLLERS
from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.scenario import load_scenario, Scenario
from swarm_teleop_core.world.pacer import OVERLOAD_POLICIES

from .bag import BagWriter
from .drive import BRIDGE_MODES, device_help, DRIVES, INPUT_TOPICS, TerminalKeyboard
from .hosts import default_host_map, host_environment, HostNetwork, load_host_map
from .processes import check_realtime_priority, DDS_PROFILES_VARIABLE, process_usage, \
    ProcessGroup, realtime_prefix, ros_environment, slave_process_name, split_evenly
from .progress import drain, Progress
from .recorder import Recorder
from .report import report
from .rundata import load_bag, RunData
from .supervisor import Supervisor

EXIT_INTERRUPTED = 130
TEARDOWN_LIMIT = 10.0  # wall seconds the ROS teardown may take at the end of a run
_TEARDOWN_BLOCKED = False


def known_topics(scenario: Scenario) -> dict[str, str]:
    """Every topic the system publishes, with its type (subscribed before nodes start)."""
    known = {topics.CLOCK: 'rosgraph_msgs/msg/Clock',
             topics.OPERATOR_FORCE: 'geometry_msgs/msg/WrenchStamped',
             topics.OPERATOR_FEEDBACK: 'geometry_msgs/msg/WrenchStamped',
             topics.WORLD_LINKS: codec.LINKS_TYPE,
             topics.WORLD_STATUS: codec.STATUS_TYPE,
             topics.DIAGNOSTICS: codec.DIAGNOSTICS_TYPE,
             topics.WORLD_MARKERS: 'visualization_msgs/msg/MarkerArray',
             '/rosout': 'rcl_interfaces/msg/Log'}  # node warnings, for viewers
    ports = slave_ports(scenario)  # the topics and types of each slave's model
    for i, port in enumerate(ports, start=1):
        known[port.state_topic] = port.state_type_name
        known[port.command_topic] = port.command_type_name
        known[topics.controller_state(i)] = codec.CONTROLLER_STATE_TYPE
    for i, j in scenario.tree.edges:
        known[ports[j].relay_topic(i + 1)] = ports[j].relay_type_name
        known[ports[i].relay_topic(j + 1)] = ports[i].relay_type_name
    return known


def decoded_topics(scenario: Scenario) -> set[str]:
    """Topics the runner decodes live, for the progress line and the supervisor; the metrics
    are computed from the bag once it is closed, so recording costs no decoding."""
    return {topics.WORLD_STATUS}


def raw_topics(scenario: Scenario) -> set[str]:
    """Topics the runner keeps undecoded, only the newest message (``/world/links``, decoded
    when the progress line is drawn)."""
    return {topics.WORLD_LINKS}


def stamped_topics(scenario: Scenario) -> set[str]:
    """Topics whose stamps the runner reads live from the raw bytes (when a slave last
    answered, to date a death)."""
    return {port.command_topic for port in slave_ports(scenario)}


def sim_stamped_topics(scenario: Scenario) -> set[str]:
    """Topics whose messages start with a sim-time stamp (a header, or /clock's time): their
    MCAP log time is that stamp. The others (/rosout, the markers, /world/start) are logged at
    the last /clock time."""
    return set(known_topics(scenario)) - {'/rosout', topics.WORLD_MARKERS}


def prepare_design(scenario: Scenario, force: bool, compute_delay: int = 0) -> Design:
    """The design to run, validated for relays ``scenario.relay_delay_steps`` periods late and
    the force ``compute_delay`` periods late. Refused unless ``force``: a design whose sampled
    run at the period lost a link (explicit parameters, or an auto search that found no stable
    pick). A design Theorem 1 rejects has no gains and cannot run at all."""
    design = make_design(scenario, compute_delay=compute_delay)
    validated = design.validation is not None and design.validation.get('links_kept', False)
    if design.feasible and validated:
        return design
    if not math.isfinite(design.P) or design.K0.size == 0:
        raise SwarmTeleopError(f'infeasible design: {design.failure} (Theorem 1 gives no gains '
                               'to run, even with --force)')
    why = design.failure or (f'its sampled run at h = {scenario.period:g} s does not keep '
                             'every link')
    if not force:
        raise SwarmTeleopError(f'infeasible design refused (use --force to run it anyway): '
                               f'{why}')
    design.forced = why
    return design


def default_slaves_per_process(n_slaves: int, cores: int | None = None) -> int:
    """Slaves per process when not given: one process per core for the slaves (fewer
    processes, participants and wake-ups than one per slave; see README, "Large swarms")."""
    cores = cores or os.cpu_count() or 1
    return max(1, -(-n_slaves // cores))


def placement(scenario: Scenario, args: argparse.Namespace) -> dict[int, list[int]]:
    """Which slaves run on which host: all on this one (host 0) without ``--hosts``; else
    the ``--host-map`` file's, or contiguous blocks over hosts 1..K-1."""
    if not args.hosts:
        return {0: list(range(1, scenario.n_slaves + 1))}
    if args.host_map:
        return load_host_map(args.host_map, scenario.n_slaves, args.hosts)
    return default_host_map(scenario.n_slaves, args.hosts)


def start_nodes(group: ProcessGroup, scenario_file: Path, design_file: Path, scenario: Scenario,
                design: Design, args: argparse.Namespace, duration: float,
                hosts: dict[int, list[int]]) -> dict[int, list[str]]:
    """The world, the N slaves (one process each, or composed K per ``slave_group`` process)
    and the master bridge, as separate processes; the world and the bridge on host 0, the
    slaves as ``hosts`` says. Returns the process names per host."""
    common = {'scenario_file': str(scenario_file)}
    executor = ('--executor', args.executor)
    # the control loop's processes (not the recorder, not the live view)
    rt = realtime_prefix(getattr(args, 'rt_priority', 0))
    faults = {'relay_drop_probability': args.relay_drop,
              'relay_delay_steps': args.relay_delay or 0,
              'fault_seed': args.fault_seed}
    group.start('world_sim', 'world_sim_node', 'world_sim',
                {**common, 'clock_mode': args.mode, 'duration': duration, 'exit_at_end': True,
                 'min_subscribers': 2, 'wait_for_start_signal': True, 'linger': 2.0,
                 'monitor_every': args.monitor_every, 'on_overload': args.on_overload,
                 'design_compute_delay_steps': design.compute_delay_steps,
                 **faults}, executor, prefix=rt)  # the recorder gets the first and last step
    # no use_sim_time for the slaves: their time is their own state's stamp and they never
    # read the node clock, so a /clock subscription each would be one more delivery and
    # Python callback per slave and step (and N more readers of every /clock write)
    slave_params = {**common, 'design_file': str(design_file), 'controller': args.controller,
                    'clock_mode': args.mode,
                    'monitor_every': args.monitor_every,
                    # the world and the recorder; the recorder and the live view
                    'min_force_subscribers': 2,
                    'min_state_subscribers': 1 + (args.live is not None)}
    names: dict[int, list[str]] = {0: ['world_sim', 'master_bridge', 'experiment (recorder)']}
    for host, ids in hosts.items():
        for chunk in split_evenly(ids, args.slaves_per_process):
            name = slave_process_name(chunk)
            names.setdefault(host, []).append(name)
            if len(chunk) == 1:
                group.start(name, 'swarm_slave_node', 'slave',
                            {**slave_params, 'slave_id': chunk[0]}, executor, host=host,
                            prefix=rt)
            else:
                group.start(name, 'swarm_slave_node', 'slave_group', slave_params,
                            ('--slaves', topics.format_slave_ids(chunk), *executor), host=host,
                            prefix=rt)
    group.start('master_bridge', 'master_bridge_node', 'master_bridge',
                {**common, 'mode': input_mode(args), 'use_sim_time': True}, executor,
                prefix=rt)
    if args.live is not None:
        group.start('live_view', 'swarm_bringup', 'live_view',
                    {**common, 'port': args.live, 'design_file': str(design_file)}, executor)
        names[0].append('live_view')
    return names


def input_mode(args: argparse.Namespace) -> str:
    """The master bridge's mode: the scenario's force profile, or the driving device's."""
    return BRIDGE_MODES.get(getattr(args, 'drive', None), 'profile')


def run_config(args: argparse.Namespace, design: Design, scenario: Scenario) -> dict[str, str]:
    """What ran, as the bag's ``run`` metadata (so replot and compare know it from the bag)."""
    return {'controller': args.controller, 'clock_mode': args.mode,
            'input_mode': input_mode(args), 'drive': args.drive or '',
            'input_topic': INPUT_TOPICS[args.drive] if args.drive else '',
            'design': design.method,
            'design_relay_delay_steps': str(design.relay_delay_steps),
            'design_compute_delay_steps': str(design.compute_delay_steps),
            'relay_delay_steps': str(args.relay_delay or 0),
            'relay_drop_probability': repr(args.relay_drop),
            'duration': repr(_world_duration(args, scenario)),
            'command': ' '.join(sys.argv)}


def _world_duration(args: argparse.Namespace, scenario: Scenario | None) -> float:
    """The world's duration: a driven session without ``--duration`` never ends by itself
    (0); otherwise the scenario's, or ``--duration``."""
    if getattr(args, 'drive', None) and args.duration is None:
        return 0.0
    if args.duration is not None:
        return float(args.duration)
    return float(scenario.duration) if scenario is not None else float('nan')


# what a run writes into its --out folder (besides the scenario copy and the logs folder)
RUN_OUTPUTS = ('run.mcap', 'metrics.json', 'design.json', 'foxglove_layout.json',
               'ros_teardown_blocked.txt')


def prepare_output(out: Path, overwrite: bool) -> None:
    """Refuse a folder that holds another run (its bag next to new figures would mislead),
    unless ``overwrite``: then that run's outputs are removed first, and nothing else."""
    from .plots import FORMATS, RUN_FIGURES
    figures = [f'{name}.{ext}' for name in RUN_FIGURES for ext in FORMATS]
    found = [name for name in (*RUN_OUTPUTS, *figures) if (out / name).exists()]
    if not found:
        return
    if not overwrite:
        shown = ', '.join(found[:3]) + (f' and {len(found) - 3} more' if len(found) > 3 else '')
        raise SwarmTeleopError(f'--out {out}: holds another run ({shown}); give another folder, '
                               'or --overwrite to replace that run')
    for name in found:
        (out / name).unlink()
    if (out / 'logs').is_dir():
        shutil.rmtree(out / 'logs')


def run(args: argparse.Namespace) -> int:
    scenario = _scenario(args)
    out = Path(args.out)
    prepare_output(out, args.overwrite)
    out.mkdir(parents=True, exist_ok=True)
    compute_delay = 1 if args.mode == 'realtime' else 0
    args.slaves_per_process = args.slaves_per_process or \
        default_slaves_per_process(scenario.n_slaves)
    hosts = placement(scenario, args)
    if args.hosts:
        HostNetwork.check_privileges()
    check_realtime_priority(args.rt_priority)
    print(f'designing {scenario.name} for h = {scenario.period:g} s, relays '
          f'{scenario.relay_delay_steps} period(s) late'
          f'{", force one period late (realtime)" if compute_delay else ""} ...', flush=True)
    design = prepare_design(scenario, args.force, compute_delay)
    if design.period is not None and design.period != scenario.period:  # arms (period.py)
        print(f'the design shortened the period to h = {design.period:g} s', flush=True)
        scenario = scenario.with_period(design.period)
    scenario_copy = _write_inputs(out, args.scenario, design, scenario)
    domain_id = args.domain_id if args.domain_id is not None else \
        int(os.environ.get('ROS_DOMAIN_ID', str(1 + os.getpid() % 100)))
    env = ros_environment(domain_id)
    network = None
    if args.hosts:  # host 0 is where this process (the recorder), the world and bridge run
        network = HostNetwork(domain_id, args.hosts)
        env = {**env, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID',
                                           DDS_PROFILES_VARIABLE) if k in env})
    try:
        if network is not None:
            network.create()
            print(f'network: {args.hosts} hosts in namespaces {network.prefix}h0..'
                  f'h{args.hosts - 1} on {network.subnet}', flush=True)
            network.enter(0)
        return _record_run(args, scenario, design, scenario_copy, out, domain_id, env, hosts,
                           network)
    finally:
        if network is not None:
            for problem in network.remove():
                print(f'experiment: warning: could not remove {problem}', file=sys.stderr)


def _record_run(args: argparse.Namespace, scenario: Scenario, design: Design,
                scenario_copy: Path, out: Path, domain_id: int, env: dict[str, str],
                hosts: dict[int, list[int]], network: HostNetwork | None) -> int:
    """Start the nodes, record the run until it ends, write the results."""
    bag = BagWriter(out / 'run.mcap')
    bag.add_metadata('scenario', {'file': str(args.scenario),
                                  'text': Path(args.scenario).read_text()})
    bag.add_metadata('design', {'json': json.dumps(jsonable(design.to_dict()))})
    bag.add_metadata('run', run_config(args, design, scenario))
    live = RunData(scenario)  # what the progress line and the supervisor need
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor(args.executor, context)
    group = ProcessGroup(env, out / 'logs', None if network is None else (
        lambda host: (network.command(host), env if host == 0 else host_environment(env))))
    world_duration = _world_duration(args, scenario)
    progress = Progress(scenario, duration=world_duration)
    limit = args.timeout or (math.inf if world_duration == 0 else 60.0 + 30.0 * world_duration)
    supervisor = Supervisor(group, live, limit,
                            args.tolerate_slave_death, say=lambda text: _say(progress, text),
                            network=network, placement=hosts)
    # Ctrl-C only sets a flag: raised inside a message callback (C code) it would surface as an
    # unrelated error; the loop below turns it into an orderly stop.
    stop_requested = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop_requested.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    recorder = None
    keyboard: TerminalKeyboard | None = None
    nodes: dict[int, list[str]] = {}
    started = time.monotonic()
    sampled = 0.0
    own_cpu = time.process_time()
    try:
        recorder = Recorder(bag, known_topics(scenario), live.add, decoded_topics(scenario),
                            live.add_force_stamp, stamped_topics(scenario),
                            sim_stamped_topics(scenario), live.add_raw, raw_topics(scenario),
                            context=context)
        executor.add_node(recorder)
        deaths = recorder.create_publisher(UInt32MultiArray, topics.WORLD_DEAD_SLAVES,
                                           LATCHED_QOS)
        supervisor.on_slave_death = lambda ids: deaths.publish(UInt32MultiArray(data=ids))
        if args.drive == 'keyboard':
            keyboard = TerminalKeyboard(recorder, scenario, args.keys, args.speed)
        nodes = start_nodes(group, scenario_copy, out / 'design.json', scenario, design, args,
                            _world_duration(args, scenario), hosts)
        if args.drive:
            _say(progress, f'experiment: driving session: {device_help(args.drive)}; '
                 f'|f| <= f_bar = {scenario.f_bar:g} N; '
                 + (keyboard.layout.help if keyboard else 'Ctrl-C ends it'))
        while True:
            if stop_requested.is_set():
                raise KeyboardInterrupt
            drain(executor, recorder, 0.0)
            if keyboard is not None:
                keyboard.poll()
                progress.command = keyboard.status()
                if keyboard.quit:
                    _end_by_operator(supervisor, started, 'q pressed')
                    drain(executor, recorder, 0.3)  # the zero command, and what came with it
                    break
            wall = time.monotonic() - started
            if wall - sampled > 0.5:
                group.sample_usage()
                sampled = wall
            progress.show(live, wall)
            if not supervisor.poll(wall, lambda: drain(executor, recorder, 0.3)):
                break
    except KeyboardInterrupt:
        if args.drive:  # how an operator ends a session: not an error
            _end_by_operator(supervisor, started, 'Ctrl-C' if stop_requested.is_set() else
                             'interrupted')
            _say(progress, 'experiment: session ended by the operator; stopping the nodes and '
                 'saving the record')
        else:
            supervisor.code, supervisor.reason = EXIT_INTERRUPTED, 'interrupted (Ctrl-C)'
            supervisor.events.append({'event': 'interrupted',
                                      'wall_time': time.monotonic() - started})
            _say(progress, 'experiment: interrupted; stopping the nodes and saving what was '
                 'recorded')
    finally:
        if keyboard is not None:
            keyboard.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        group.stop()
        traffic = network.counters() if network is not None else {}
        supervisor.date_deaths()
        # nothing spins any more, so no callback writes: the bag is complete and closed
        # before the ROS teardown, which Fast DDS can block (seen once after an overloaded
        # 48-slave realtime run, inside Publisher.destroy)
        bag.add_metadata('events', {'json': json.dumps(supervisor.events),
                                    'reason': supervisor.reason})
        bag.close()
        _shut_down_ros(executor, recorder, context, report=out / 'ros_teardown_blocked.txt')
    usage = dict(group.usage)
    own = process_usage(os.getpid()) or {}
    usage['experiment (recorder)'] = {**own, 'cpu_s': time.process_time() - own_cpu}
    progress.show(live, time.monotonic() - started, force=True)
    progress.done()
    data = load_bag(out / 'run.mcap', scenario, args.monitor_every)
    supervisor.data = data  # the bag's controller states date a death the live view missed
    supervisor.date_deaths()
    host_report = None if network is None else \
        hosts_report(network, nodes, hosts, traffic, data.answer_latencies())
    return report(out, scenario, design, data, supervisor.events, args, supervisor.code,
                  supervisor.reason, time.monotonic() - started, usage, host_report)


def _end_by_operator(supervisor: Supervisor, started: float, how: str) -> None:
    """A driven session ends when the operator says so: recorded, exit code 0."""
    supervisor.reason = f'ended by the operator ({how})'
    supervisor.events.append({'event': 'ended_by_operator', 'how': how,
                              'sim_time': supervisor.data.last_status.get('sim_time', 0.0),
                              'wall_time': time.monotonic() - started})


def hosts_report(network: HostNetwork, nodes: dict[int, list[str]],
                 hosts: dict[int, list[int]], traffic: dict[int, dict[str, int]],
                 latencies: dict[int, Any]) -> dict[str, Any]:
    """metrics.json's ``hosts``: per host its namespace, address, processes and slaves, the
    traffic through its interface and the pose -> force latency of its slaves."""
    import numpy as np
    result = {}
    for host in network.hosts:
        ids = hosts.get(host.index, [])
        samples = [latencies[i - 1] for i in ids if i - 1 in latencies]
        values = np.concatenate(samples) if samples else np.zeros(0)
        result[str(host.index)] = {
            **host.to_dict(), 'nodes': nodes.get(host.index, []), 'slaves': ids,
            **traffic.get(host.index, {}),
            'latency_median_ms': float(np.median(values)) if values.size else None,
            'latency_p99_ms': float(np.percentile(values, 99)) if values.size else None}
    return result


def _shut_down_ros(executor: Any, recorder: Recorder | None,
                   context: rclpy.Context, limit: float = TEARDOWN_LIMIT,
                   report: Path | None = None) -> None:
    """Destroy the recorder and the context, giving up after ``limit`` seconds: the bag is
    closed by then, and a blocked teardown must not hang the runner (the process then exits
    without waiting for it, see ``main``).

    A Fast DDS call can also block for good while holding the GIL (seen: a shared-memory port
    whose mutex was never released, locked from inside ``rcl_logging_fini``); then no Python
    thread runs again, so a watchdog in C (faulthandler) ends the process with exit code 1
    after ``limit`` + 5 s, writing why and where to ``report``."""
    def teardown() -> None:
        if recorder is not None:
            executor.remove_node(recorder)
            recorder.destroy_node()
        rclpy.try_shutdown(context=context)
    watchdog = None
    if report is not None:
        watchdog = report.open('w')
        watchdog.write('experiment: the ROS teardown blocked inside Fast DDS while holding '
                       "Python's lock, so the runner ended itself (exit code 1). The bag is "
                       'complete: `replot` recomputes the figures and metrics from it. Where '
                       'it blocked:\n')
        watchdog.flush()
        faulthandler.dump_traceback_later(limit + 5.0, exit=True, file=watchdog)
    worker = threading.Thread(target=teardown, name='ros-teardown', daemon=True)
    worker.start()
    worker.join(limit)
    if watchdog is not None:
        faulthandler.cancel_dump_traceback_later()
        watchdog.close()
        report.unlink()
    if worker.is_alive():
        global _TEARDOWN_BLOCKED
        _TEARDOWN_BLOCKED = True
        print(f'experiment: warning: the ROS teardown did not finish within {limit:g} s; '
              'exiting without it (the bag and the results are complete)', file=sys.stderr)


def _say(progress: Progress, text: str) -> None:
    """A message on stderr, on a line of its own below the status line."""
    progress.done()
    print(text, file=sys.stderr)


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario as the flags change it: duration, and the relay delay to design for."""
    args.scenario = installed_config(args.scenario)
    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        if not args.duration > 0:
            raise SwarmTeleopError(f'--duration must be positive, got {args.duration:g}')
        scenario = scenario.with_duration(args.duration)
    design_delay = args.design_relay_delay if args.design_relay_delay is not None else \
        args.relay_delay if args.relay_delay is not None else scenario.relay_delay_steps
    return scenario.with_relay_delay(design_delay)


def _write_inputs(out: Path, scenario_file: str, design: Design,
                  scenario: Scenario | None = None) -> Path:
    """design.json and a copy of the scenario in ``out`` (what the nodes read); with the
    period the design chose when it differs from the file's."""
    (out / 'design.json').write_text(json.dumps(jsonable(design.to_dict()), indent=1))
    try:
        from .layout import layout_json
        (out / 'foxglove_layout.json').write_text(layout_json(load_scenario(scenario_file)))
    except ImportError:  # foxglove-sdk is not installed (apt set-up without it): no layout
        pass
    (out / 'logs').mkdir(exist_ok=True)
    scenario_copy = out / 'scenario.yaml'
    if scenario is not None and scenario.period != load_scenario(scenario_file).period:
        import yaml
        scenario_copy.write_text(yaml.safe_dump(scenario.raw, sort_keys=False))
    elif Path(scenario_file).resolve() != scenario_copy.resolve():
        shutil.copyfile(scenario_file, scenario_copy)
    return scenario_copy


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--out', required=True, help='output directory (refused when it holds '
                        'another run, unless --overwrite)')
    parser.add_argument('--overwrite', action='store_true',
                        help="replace the run already in --out (its bag, metrics, figures "
                        'and logs)')
    parser.add_argument('--controller', choices=CONTROLLERS, default='tree_connectivity')
    parser.add_argument('--mode', choices=topics.CLOCK_MODES, default=None,
                        help='clock mode (default lockstep; realtime with --drive)')
    parser.add_argument('--drive', choices=DRIVES, default=None,
                        help="an operator's session: realtime, the bridge listening to this "
                        'device (twist: /cmd_vel; joy: /joy; keyboard: this terminal; wrench: '
                        '/master/wrench_input), open-ended unless --duration; see README, '
                        '"Driving the swarm"')
    parser.add_argument('--keys', default='wasd', choices=('wasd', 'twist_keyboard'),
                        help='--drive keyboard: key layout (default wasd; twist_keyboard: '
                        "teleop_twist_keyboard's)")
    parser.add_argument('--speed', type=float, default=0.5,
                        help='--drive keyboard: speed of a key press [m/s] (the bridge asks '
                        '5 N per m/s, saturated at f_bar)')
    parser.add_argument('--force', action='store_true',
                        help='run a design that failed its sampled-stability check')
    parser.add_argument('--duration', type=float, default=None,
                        help='override the scenario\'s sim.duration [s]')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID)')
    parser.add_argument('--timeout', type=float, default=None,
                        help='wall-clock limit [s] (default 60 + 30 x duration)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--relay-drop', type=float, default=0.0,
                        help='fault injection: probability that a relayed pose is dropped')
    parser.add_argument('--relay-delay', type=int, default=None, metavar='D',
                        help='fault injection: relayed poses arrive D periods late; the design '
                        'is made for D too (default: no injected delay, the design for the '
                        "scenario's control.relay_delay_steps)")
    parser.add_argument('--design-relay-delay', type=int, default=None, metavar='D',
                        help='design for relays D periods late whatever is injected (e.g. 0 to '
                        'run the delay-blind design against --relay-delay)')
    parser.add_argument('--fault-seed', type=int, default=0, help='seed of the drops')
    parser.add_argument('--slaves-per-process', type=int, default=None, metavar='K',
                        help='compose K slave nodes per slave_group process (1: one `slave` '
                        'process each; default: N / cores, rounded up)')
    parser.add_argument('--executor', choices=EXECUTORS, default='events',
                        help='executor of every node process (default: events)')
    parser.add_argument('--rt-priority', type=int, default=0, metavar='P',
                        help='run the world, the slaves and the bridge under SCHED_FIFO at '
                        'priority P (1..99; needs root or an rtprio limit; default 0: off)')
    parser.add_argument('--monitor-every', type=int, default=1, metavar='M',
                        help='publish monitoring topics (controller state, world status, '
                        'markers) every M steps; control topics go out every step')
    parser.add_argument('--on-overload', choices=OVERLOAD_POLICIES, default='slow',
                        help='realtime: when forces come later than a period, slow the world '
                        'down until they are in time (default), stop the run, or only warn')
    parser.add_argument('--live', type=int, nargs='?', const=8765, default=None,
                        metavar='PORT', help='serve the run live to Foxglove on '
                        'ws://localhost:PORT (default 8765; see README, "Viewing a run")')
    parser.add_argument('--tolerate-slave-death', action='store_true',
                        help='a slave that dies is recorded and the run goes on without it '
                        '(the world applies zero force for it); default: stop the run')
    parser.add_argument('--hosts', type=int, default=None, metavar='K',
                        help='run across K emulated hosts (network namespaces on a private '
                        'bridge; needs root): the world, bridge and recorder on host 0, the '
                        'slaves on hosts 1..K-1 (see README, "Deploying on robots")')
    parser.add_argument('--host-map', default=None, metavar='FILE',
                        help='with --hosts: YAML "hosts: {1: [1, 2], 2: \'3-6\'}" saying '
                        'which slaves run on which host (default: contiguous blocks)')
    args = parser.parse_args(argv)
    if args.drive and args.mode == 'lockstep':
        parser.error('--drive runs in realtime (an operator drives in wall-clock time); leave '
                     '--mode out or give --mode realtime')
    args.mode = args.mode or ('realtime' if args.drive else 'lockstep')
    if not args.speed > 0:
        parser.error('--speed must be positive')
    if args.drive and args.hosts:
        parser.error('--drive cannot be combined with --hosts yet')
    if args.hosts is not None and args.hosts < 2:
        parser.error('--hosts must be >= 2 (host 0 runs the world, the others the slaves)')
    if args.host_map and not args.hosts:
        parser.error('--host-map needs --hosts K')
    if args.hosts and args.live is not None:
        parser.error('--live cannot be combined with --hosts: the view would be served '
                     "inside host 0's namespace, out of this machine's reach")
    if args.slaves_per_process is not None and args.slaves_per_process < 1:
        parser.error('--slaves-per-process must be >= 1')
    if args.monitor_every < 1:
        parser.error('--monitor-every must be >= 1')
    if args.live is not None and not 0 <= args.live <= 65535:
        parser.error('--live: the port must be in 0..65535')
    try:
        code = run(args)
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    if _TEARDOWN_BLOCKED:  # the interpreter's exit would wait on the blocked DDS call
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())

"""One run's session: the nodes started from the launch plan, the recording and supervision
until the run ends, the orderly stop and the ROS teardown, then the report."""

from __future__ import annotations

import dataclasses
import faulthandler
import json
import os
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any

import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String, UInt32MultiArray
from swarm_ros_common import LATCHED_QOS, make_executor
from swarm_teleop_core import topics
from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.operator_input import describe_tracking
from swarm_teleop_core.scenario import Scenario

from .bag import BagWriter
from .drive import check_device, device_command, device_help, follow_line, speed_limit, \
    TerminalKeyboard, VELOCITY_DRIVES
from .hosts import HostNetwork
from .launch_plan import launch_plan, LaunchPlan, RECORDER, ros_variables
from .middleware import base_environment
from .processes import check_realtime_priority, process_usage, ProcessGroup, ros_environment
from .progress import drain, Progress
from .recorded_topics import decoded_topics, GROUND_TRUTH, known_topics, plant_topics, \
    raw_topics, sim_stamped_topics, stamped_topics
from .recorder import Recorder
from .report import hosts_report, report
from .rundata import load_bag, run_window, RunData
from .runconfig import RunConfig
from .run_files import output_folder, prepare_design, prepare_output, write_inputs
from .supervisor import EXIT_NODE_DIED, Supervisor

EXIT_INTERRUPTED = 130
TEARDOWN_LIMIT = 10.0  # wall seconds the ROS teardown may take at the end of a run
TEARDOWN_BLOCKED = False  # set when the teardown was given up: the process must _exit


def run_metadata(config: RunConfig, design: Design) -> dict[str, str]:
    """What ran, as the bag's ``run`` metadata (so replot and compare know it from the bag)."""
    return {'controller': config.controller, 'clock_mode': config.mode,
            'input_mode': config.input_mode, 'drive': config.drive or '',
            'input_topic': config.input_topic, 'namespace': config.namespace,
            'design': design.method,
            'design_relay_delay_steps': str(design.relay_delay_steps),
            'design_compute_delay_steps': str(design.compute_delay_steps),
            'relay_delay_steps': str(config.relay_delay_steps),
            'relay_drop_probability': repr(config.relay_drop),
            'duration': repr(config.world_duration), 'plant': config.plant,
            'command': ' '.join(config.command),
            'clock_epoch_ns': str(config.clock_epoch_ns), **latency_metadata(config)}


def latency_metadata(config: RunConfig) -> dict[str, str]:
    """The latency the design covered and where it came from, the input delay (realtime)."""
    if config.mode != 'realtime':
        return {}
    covered = config.design_latency
    return {'latency_source': str(covered['source']),
            'latency_design_p99_ms': repr(1e3 * float(covered['p99_s'])),  # type: ignore
            'latency_covered_ms': repr(1e3 * float(covered['covered_s'])),  # type: ignore
            'design_input_delay_periods': repr(float(config.compute_delay_steps)),
            'input_delay_parts_s': json.dumps(config.input_delay_parts)}


def run(config: RunConfig) -> int:
    """The run of ``config``, from the design to the report; its exit code."""
    # every check that needs no design first: a refusal must not cost the design's time
    prepare_output(config.out, config.overwrite)
    check_device(config.drive)
    if config.hosts:
        HostNetwork.check_privileges()
    check_realtime_priority(config.rt_priority)
    if config.calibrate:
        config = calibrate(config)
    with output_folder(config.out):  # removed again if this fails before the run starts
        design, scenario = _design(config)
        write_inputs(config.out, config.scenario_file, design, scenario, config.namespace)
    return _run(config, design, scenario)


def calibrate(config: RunConfig) -> RunConfig:
    """--calibrate: a short run of the same swarm (N, h, processes, middleware, plant) under
    the scenario's force profile into OUT/calibration, whose measured pose -> force latency
    goes into the latency cache; then the configuration with the layout's latency."""
    seconds = config.calibrate
    short = dataclasses.replace(
        config, out=config.out / 'calibration', calibrate=0.0, duration=seconds, drive=None,
        live=None, no_plots=True, overwrite=True, on_latency='warn', timeout=None)
    print(f'calibrating: {seconds:g} s of {config.scenario.name} to measure the pose -> force '
          f'latency of this layout (in {short.out})', flush=True)
    code = run(short)
    measured = dataclasses.replace(config, measured_latency=None).with_measured_latency()
    if measured.measured_latency is None:
        raise SwarmTeleopError(f'--calibrate: the calibration run (exit {code}) measured no '
                               f'pose -> force latency; see {short.out}/logs')
    m = measured.measured_latency
    print(f'calibrated: pose -> force p99 {1e3 * m.p99:.1f} ms (the largest of the last '
          f'{m.runs} run(s) of this layout)', flush=True)
    return measured


def _design(config: RunConfig) -> tuple[Design, Scenario]:
    """The design of the run (refused unless runnable), and the scenario it runs (with the
    period the design chose)."""
    scenario = config.scenario
    compute_delay = config.compute_delay_steps
    print(f'designing {scenario.name} ({config.scenario_file}) for h = {scenario.period:g} s, '
          'relays '
          f'{scenario.relay_delay_steps} period(s) late'
          f'{f", forces {compute_delay:.3g} period(s) late" if compute_delay else ""}'
          f'{", some forces a period late (realtime)" if config.lateness else ""} ...',
          flush=True)
    if config.mode == 'realtime':
        covered = config.design_latency
        print(f'the design covers a pose -> force latency of '
              f'{1e3 * float(covered["covered_s"]):.1f} ms ({covered["source"]}'  # type: ignore
              + (f': p99 {1e3 * float(covered["p99_s"]):.1f} ms with the margin'  # type: ignore
                 if covered['source'] != 'assumed' else
                 ': not measured for this host and layout yet; --calibrate SECONDS measures it')
              + ')', flush=True)
        if config.expected_real_time_factor < 1.0:
            print(f'note: that is more than the period h = {scenario.period:g} s: the world '
                  'will slow down until the forces come in time (real-time factor about '
                  f'{config.expected_real_time_factor:.2g}; --on-overload)', flush=True)
    design = prepare_design(scenario, config.force, compute_delay, config.lateness,
                            driven=config.drive is not None, budget=config.budget)
    if config.plant != 'sim':
        _say_limits(scenario, design)
    if design.period is not None and design.period != scenario.period:  # arms (period.py)
        print(f'the design shortened the period to h = {design.period:g} s', flush=True)
        scenario = scenario.with_period(design.period)
    if config.drive:
        print(follow_line(design, scenario), flush=True)
    return design, scenario


def _run(config: RunConfig, design: Design, scenario: Scenario) -> int:
    """Start, record and report the run of a design already written into the folder."""
    if config.plant != 'sim':  # t = 0 of the run clock: now, as the nodes start
        config = dataclasses.replace(config, clock_epoch_ns=time.time_ns())
    plan = launch_plan(config)
    domain_id = config.domain_id
    # every process starts from this, with its launch plan's variables over it (the
    # middleware's: ros_variables); this process (the recorder) is on host 0
    env = base_environment(ros_environment(domain_id), config.rmw)
    own = ros_variables(config, 0)
    if config.discovery_server is not None:
        own['ROS_SUPER_CLIENT'] = 'TRUE'  # the recorder subscribes to topics as they appear
    for key in set(os.environ) - set(env):
        del os.environ[key]
    os.environ.update(own)
    network = None
    if config.hosts:  # host 0 is where this process (the recorder), the world and bridge run
        network = HostNetwork(domain_id, config.hosts, multicast=config.multicast)
    try:
        if network is not None:
            network.create()
            print(f'network: {config.hosts} hosts in namespaces {network.prefix}h0..'
                  f'h{config.hosts - 1} on {network.subnet}'
                  f'{"" if config.multicast else ", no multicast"}', flush=True)
            network.enter(0)
        return _record_run(config, plan, scenario, design, env, network)
    finally:
        if network is not None:
            for problem in network.remove():
                print(f'experiment: warning: could not remove {problem}', file=sys.stderr)


def _record_run(config: RunConfig, plan: LaunchPlan, scenario: Scenario, design: Design,
                env: dict[str, str], network: HostNetwork | None) -> int:
    """Start the nodes, record the run until it ends, write the results."""
    out = config.out
    bag = BagWriter(out / 'run.mcap')
    bag.add_metadata('scenario', {'file': str(config.scenario_file),
                                  'text': Path(config.scenario_file).read_text()})
    bag.add_metadata('design', {'json': json.dumps(jsonable(design.to_dict()))})
    bag.add_metadata('run', run_metadata(config, design))
    live = RunData(scenario, namespace=config.namespace)  # for the progress line, supervisor
    # the nodes of this process (recorder, keyboard) in the swarm's namespace too
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=config.domain_id,
               args=['--ros-args', *config.ros_arguments],
               signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor(config.executor, context)
    group = ProcessGroup(env, config.log_dir, None if network is None else (
        lambda host: (network.command(host), env)))
    progress = Progress(scenario, duration=config.world_duration,
                        from_start=config.plant != 'sim')
    supervisor = Supervisor(group, live, config.time_limit,
                            config.tolerate_slave_death, say=lambda text: _say(progress, text),
                            network=network, placement=config.placement,
                            slaves_of=plan.slaves_of(), world=plan.world)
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
    startup: dict[str, Any] = {'rmw': config.rmw, 'discovery': config.discovery,
                               'server': str(config.discovery_server or '') or None}
    traffic_before = network.counters() if network is not None else {}
    own_cpu = time.process_time()
    try:
        known = {**known_topics(scenario, config.safety), **plant_topics(config)}
        recorder = Recorder(bag, known, live.add, decoded_topics(scenario),
                            live.add_force_stamp, stamped_topics(scenario),
                            sim_stamped_topics(scenario) | ({GROUND_TRUTH} & set(known)),
                            live.add_raw, raw_topics(scenario), context=context)
        executor.add_node(recorder)
        deaths = recorder.create_publisher(UInt32MultiArray, topics.WORLD_DEAD_SLAVES,
                                           LATCHED_QOS)
        supervisor.on_slave_death = lambda ids: deaths.publish(UInt32MultiArray(data=ids))
        dead_processes = recorder.create_publisher(String, topics.WORLD_DEAD_PROCESSES,
                                                   LATCHED_QOS)
        if config.drive == 'keyboard':
            keyboard = TerminalKeyboard(recorder, scenario, config.keys, config.speed)
        for spec in plan.processes:
            group.start(spec.name, spec.package, spec.executable, spec.parameters,
                        spec.arguments, host=spec.host, prefix=spec.prefix, env=spec.env,
                        ros_arguments=spec.ros_arguments, command=spec.command)
        startup['processes_started_s'] = time.monotonic() - started
        nodes = plan.names_by_host()
        if config.drive:
            _say(progress, 'experiment: driving session: '
                 f'{device_help(config.drive, config.namespace)}; '
                 f'|f| <= f_bar = {scenario.f_bar:g} N; '
                 + (keyboard.layout.help if keyboard else 'Ctrl-C ends it'))
        if config.drive in VELOCITY_DRIVES:  # drawn with the status line, when it is drawn
            limit = speed_limit(design)
            progress.command = lambda: _tracking_status(keyboard, live, recorder, limit)
        while True:
            if stop_requested.is_set():
                raise KeyboardInterrupt
            drain(executor, recorder, 0.0)
            if keyboard is not None:
                keyboard.poll()
                if keyboard.quit:
                    _end_by_operator(supervisor, started, 'q pressed')
                    # the zero command and what came with it, at most half a second: the
                    # world steps on (it is never quiet), and the record ends at q
                    drain(executor, recorder, 0.3, limit=0.5)
                    break
            wall = time.monotonic() - started
            if config.plant != 'sim' and not live.start_ns and \
                    recorder.gate_opened_system_ns is not None:  # the progress line's t = 0
                live.start_ns = int(run_window(recorder.gate_opened_system_ns,
                                               config.clock_epoch_ns, scenario.period,
                                               0.0)['start_ns'])
            if wall - sampled > 0.5:
                group.sample_usage()
                sampled = wall
            progress.show(live, wall)
            if 'first_step_s' not in startup and not _starting(
                    config, recorder, live, supervisor, startup, wall, network,
                    traffic_before):
                break
            if not supervisor.poll(wall, lambda: drain(executor, recorder, 0.3)):
                if config.safety and supervisor.code == EXIT_NODE_DIED:
                    _stop_on_death(supervisor, dead_processes, executor, recorder, live)
                break
    except KeyboardInterrupt:
        if config.drive:  # how an operator ends a session: not an error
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
        startup['stopped_s'] = time.monotonic() - started
        group.stop()
        traffic = network.counters() if network is not None else {}
        supervisor.date_deaths()
        # nothing spins any more, so no callback writes: the bag is complete and closed
        # before the ROS teardown, which Fast DDS can block (seen once after an overloaded
        # 48-slave realtime run, inside Publisher.destroy)
        bag.add_metadata('events', {'json': json.dumps(supervisor.events),
                                    'reason': supervisor.reason})
        if config.plant != 'sim' and recorder is not None and \
                recorder.gate_opened_system_ns is not None:  # count from the start signal
            bag.add_metadata('run_window', run_window(
                recorder.gate_opened_system_ns, config.clock_epoch_ns, scenario.period,
                config.world_duration))
        bag.close()
        shut_down_ros(executor, recorder, context, report=out / 'ros_teardown_blocked.txt')
    usage = dict(group.usage)
    own = process_usage(os.getpid()) or {}
    usage[RECORDER] = {**own, 'cpu_s': time.process_time() - own_cpu}
    progress.show(live, time.monotonic() - started, force=True)
    progress.done()
    data = load_bag(out / 'run.mcap', scenario, config.monitor_every, config.namespace)
    supervisor.data = data  # the bag's controller states date a death the live view missed
    supervisor.date_deaths()
    host_report = None if network is None else \
        hosts_report(network, nodes, config.placement, traffic, data.answer_latencies())
    return report(out, scenario, design, data, supervisor.events, config, supervisor.code,
                  supervisor.reason, time.monotonic() - started, usage, host_report, startup)


def _starting(config: RunConfig, recorder: Recorder, live: RunData, supervisor: Supervisor,
              startup: dict[str, Any], wall: float, network: HostNetwork | None,
              traffic_before: dict[int, dict[str, int]]) -> bool:
    """While the run starts: note when every known topic's publisher was discovered and
    when the first step came (with the hosts' traffic until then: discovery, nearly all of
    it); False, the run ended, when that has not happened within --startup-timeout."""
    if recorder.gate_opened is not None and 'publishers_seen_s' not in startup:
        startup['publishers_seen_s'] = recorder.gate_opened - (time.monotonic() - wall)
    # a network (robot plants) publishes its status before the start signal, a simulator
    # only after it: the run has started when both have happened
    if live.last_status and recorder.gate_opened is not None:
        startup['first_step_s'] = wall
        if network is not None:
            now = network.counters()
            startup['traffic'] = {str(h): {k: v - traffic_before.get(h, {}).get(k, 0)
                                           for k, v in c.items()} for h, c in now.items()}
        return True
    if wall <= config.startup_timeout:
        return True
    hint = ''
    if config.hosts and config.discovery == 'simple':
        hint = ('Simple discovery across hosts needs multicast between them'
                + (', and this network forwards none (--no-multicast)'
                   if not config.multicast else '') + '; --discovery server carries it by '
                'unicast.')
    elif config.discovery == 'server':
        hint = (f'Every process is a client of the discovery server at '
                f'{config.discovery_server}: can each host reach it?')
    supervisor.startup_timed_out(wall, recorder.unmatched(), config.startup_timeout, hint)
    return False


def _stop_on_death(supervisor: Supervisor, publisher: Any, executor: Any, recorder: Recorder,
                   live: RunData, wait: float = 3.0, hold: float = 1.5) -> None:
    """A run process died and the run ends: first tell the watchdog which (it raises the
    e-stop), wait for its stop in the status (at most ``wait`` wall seconds) and record
    ``hold`` seconds of the bridges' stop commands, so that the robots are stopped by the
    swarm, not by their own command time-outs, and the record shows it. More than a second:
    a Fast DDS writer to a killed process's shared-memory port may block for its port
    health check (1 s by default), and the robot bridges' process with it."""
    names = [e['node'] for e in supervisor.events if e['event'] == 'node_died']
    slaves = sorted({i for name in names for i in supervisor.slaves_of.get(name, ())})
    if slaves and supervisor.on_slave_death is not None:
        supervisor.on_slave_death(slaves)
    publisher.publish(String(data=','.join(names)))
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and not (
            live.safety_status is not None and live.safety_status.stopped):
        drain(executor, recorder, 0.0)
    end = time.monotonic() + hold
    while time.monotonic() < end:
        drain(executor, recorder, 0.0)


def _tracking_status(keyboard: TerminalKeyboard | None, live: RunData, recorder: Recorder,
                     limit: float) -> str:
    """A driven session's command, the swarm's measured speed and the design's limit."""
    command = keyboard.command.velocity if keyboard is not None else \
        device_command(live.newest_command, recorder.types, recorder.resolve_topic_name)
    velocity = live.swarm_velocity()
    measured = None if velocity is None else float(np.linalg.norm(velocity))
    s = live.scenario
    return describe_tracking(command, measured, limit, s.unit, s.dim)


def _end_by_operator(supervisor: Supervisor, started: float, how: str) -> None:
    """A driven session ends when the operator says so: recorded, exit code 0."""
    supervisor.reason = f'ended by the operator ({how})'
    supervisor.events.append({'event': 'ended_by_operator', 'how': how,
                              'sim_time': supervisor.data.last_status.get('sim_time', 0.0),
                              'wall_time': time.monotonic() - started})


def shut_down_ros(executor: Any, recorder: Recorder | None,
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
        global TEARDOWN_BLOCKED
        TEARDOWN_BLOCKED = True
        print(f'experiment: warning: the ROS teardown did not finish within {limit:g} s; '
              'exiting without it (the bag and the results are complete)', file=sys.stderr)


def _say_limits(scenario: Scenario, design: Design) -> None:
    """The designed swarm's peak look-ahead speeds against the robots' limits."""
    from swarm_teleop_core.limits import check_speed_limits
    check = check_speed_limits(scenario, design) if design.runnable else None
    if check is None:
        return
    peak = ', '.join(f'{p:.3g}' for p in check['peak_speed'])
    limit = ', '.join(f'{v:.3g}' for v in check['limit'])
    print(f'limits: peak look-ahead speeds under an f_bar push [{peak}] m/s, limits '
          f'min(v_max, d w_max) [{limit}] m/s: ' +
          ('within every limit' if check['ok'] else 'some commands will saturate (reported '
           'by the bridges); a saturated command voids the guarantee'), flush=True)


def _say(progress: Progress, text: str) -> None:
    """A message on stderr, on a line of its own below the status line."""
    progress.done()
    print(text, file=sys.stderr)

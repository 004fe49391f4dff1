"""``experiment SCENARIO.yaml --out DIR``: one multi-process run, recorded and analysed.

Starts the world simulator, one process per slave and the master bridge (the executables
``ros2 run`` starts), records every topic to ``DIR/run.mcap``, shows progress, stops everything
at the end, on Ctrl-C or when a node dies, and writes ``DIR/metrics.json`` and ``DIR/*.png``.
"""

from __future__ import annotations

import argparse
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
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from swarm_teleop_core import topics
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.cli.common import friendly_errors
from swarm_teleop_core.controllers import CONTROLLERS
from swarm_teleop_core.design import Design
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.scenario import load_scenario, Scenario

from .bag import BagWriter
from .processes import ProcessGroup, ros_environment
from .recorder import Recorder
from .rundata import metrics, RunData

EXIT_NODE_DIED = 1
EXIT_INTERRUPTED = 130
OVERLOAD_FRACTION = 0.8  # realtime: warn below this share of the nominal control rate


def known_topics(scenario: Scenario) -> dict[str, str]:
    """Every topic the system publishes, with its type (subscribed before nodes start)."""
    known = {topics.CLOCK: 'rosgraph_msgs/msg/Clock',
             topics.OPERATOR_FORCE: 'geometry_msgs/msg/WrenchStamped',
             topics.OPERATOR_FEEDBACK: 'geometry_msgs/msg/WrenchStamped',
             topics.WORLD_LINKS: 'std_msgs/msg/Float64MultiArray',
             topics.WORLD_STATUS: 'std_msgs/msg/Float64MultiArray',
             topics.WORLD_MARKERS: 'visualization_msgs/msg/MarkerArray'}
    for i in range(1, scenario.n_slaves + 1):
        known[topics.odom(i)] = 'nav_msgs/msg/Odometry'
        known[topics.cmd_force(i)] = 'geometry_msgs/msg/WrenchStamped'
        known[topics.controller_state(i)] = 'std_msgs/msg/Float64MultiArray'
    for i, j in scenario.tree.edges:
        known[topics.relay(i + 1, j + 1)] = 'geometry_msgs/msg/PoseStamped'
        known[topics.relay(j + 1, i + 1)] = 'geometry_msgs/msg/PoseStamped'
    return known


def decoded_topics(scenario: Scenario) -> set[str]:
    """Topics the runner reads live for progress and metrics."""
    names = {topics.OPERATOR_FORCE, topics.WORLD_LINKS, topics.WORLD_STATUS}
    for i in range(1, scenario.n_slaves + 1):
        names |= {topics.odom(i), topics.controller_state(i)}
    return names


def json_safe(value: Any) -> Any:
    """inf/nan -> None, recursively (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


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
    design.feasible = True
    design.conditions['forced'] = {'reason': why}
    return design


def drain(executor: SingleThreadedExecutor, recorder: Recorder, quiet: float,
          limit: float = 3.0) -> None:
    """Handle every pending message; with ``quiet`` > 0, until none came for that long (at
    most ``limit`` seconds)."""
    last_count, last_change = -1, time.monotonic()
    deadline = last_change + limit
    while time.monotonic() < deadline:
        for _ in range(500):
            before = recorder.received
            executor.spin_once(timeout_sec=0.0 if quiet == 0.0 else 0.01)
            if recorder.received == before:
                break
        if quiet == 0.0:
            executor.spin_once(timeout_sec=0.01)
            return
        if recorder.received != last_count:
            last_count, last_change = recorder.received, time.monotonic()
        elif time.monotonic() - last_change > quiet:
            return


class Progress:
    """One status line: sim time, links in range, smallest margin, missed steps."""

    def __init__(self, scenario: Scenario, stream=sys.stdout) -> None:
        self.scenario = scenario
        self.stream = stream
        self.tty = stream.isatty()
        self.last = 0.0

    def show(self, data: RunData, wall: float, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < (0.25 if self.tty else 2.0):
            return
        self.last = now
        sim = data.last_status.get('sim_time', 0.0)
        links = data.last_links
        if links is not None and len(links):
            in_range = int(links[:, 2].sum())
            margin = f'{links[:, 1].min():.3f}'
        else:
            in_range, margin = 0, '-'
        line = (f't = {sim:7.2f} / {self.scenario.duration:.2f} s | links in range '
                f'{in_range}/{len(self.scenario.tree.edges)} | smallest margin {margin} m | '
                f'missed steps {int(data.last_status.get("missed_steps", 0))} | '
                f'wall {wall:6.1f} s')
        if self.tty:
            self.stream.write('\r' + line)
        else:
            self.stream.write(line + '\n')
        self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def start_nodes(group: ProcessGroup, scenario_file: Path, design_file: Path, scenario: Scenario,
                args: argparse.Namespace, duration: float) -> None:
    """The world, the N slaves and the master bridge, as separate processes."""
    common = {'scenario_file': str(scenario_file)}
    faults = {'relay_drop_probability': args.relay_drop,
              'relay_delay_steps': args.relay_delay or 0,
              'fault_seed': args.fault_seed}
    group.start('world_sim', 'world_sim_node', 'world_sim',
                {**common, 'clock_mode': args.mode, 'duration': duration, 'exit_at_end': True,
                 'min_subscribers': 2, 'wait_for_start_signal': True, 'linger': 2.0,
                 **faults})  # the recorder gets the first and the last step
    for i in range(1, scenario.n_slaves + 1):
        group.start(f'slave_{i}', 'swarm_slave_node', 'slave',
                    {**common, 'slave_id': i, 'design_file': str(design_file),
                     'controller': args.controller, 'clock_mode': args.mode,
                     'use_sim_time': True})
    group.start('master_bridge', 'master_bridge_node', 'master_bridge',
                {**common, 'mode': 'profile', 'use_sim_time': True})


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        if not args.duration > 0:
            raise SwarmTeleopError(f'--duration must be positive, got {args.duration:g}')
        scenario = Scenario(**{**scenario.__dict__, 'duration': float(args.duration)})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    design_delay = args.design_relay_delay if args.design_relay_delay is not None else \
        args.relay_delay if args.relay_delay is not None else scenario.relay_delay_steps
    scenario = scenario.with_relay_delay(design_delay)
    compute_delay = 1 if args.mode == 'realtime' else 0
    print(f'designing {scenario.name} for h = {scenario.period:g} s, relays {design_delay} '
          f'period(s) late{", force one period late (realtime)" if compute_delay else ""} ...',
          flush=True)
    design = prepare_design(scenario, args.force, compute_delay)
    (out / 'design.json').write_text(json.dumps(json_safe(design.to_dict()), indent=1))
    scenario_copy = out / 'scenario.yaml'
    if Path(args.scenario).resolve() != scenario_copy.resolve():
        shutil.copyfile(args.scenario, scenario_copy)
    domain_id = args.domain_id if args.domain_id is not None else \
        int(os.environ.get('ROS_DOMAIN_ID', str(1 + os.getpid() % 100)))
    env = ros_environment(domain_id)
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    (out / 'logs').mkdir(exist_ok=True)
    bag = BagWriter(out / 'run.mcap')
    bag.add_metadata('scenario', {'file': str(args.scenario),
                                  'text': Path(args.scenario).read_text()})
    bag.add_metadata('design', {'json': json.dumps(json_safe(design.to_dict()))})
    data = RunData(scenario)
    events: list[dict[str, Any]] = []
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    group = ProcessGroup(env, out / 'logs')
    # Ctrl-C only sets a flag: raised inside a message callback (C code) it would surface as an
    # unrelated error; the loop below turns it into an orderly stop.
    stop_requested = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop_requested.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    recorder = None
    code, reason = 0, 'finished'
    started = time.monotonic()
    progress = Progress(scenario)
    try:
        recorder = Recorder(bag, known_topics(scenario), data.add, decoded_topics(scenario),
                            context=context)
        executor.add_node(recorder)
        start_nodes(group, scenario_copy, out / 'design.json', scenario, args,
                    scenario.duration)
        limit = args.timeout if args.timeout else 60.0 + 30.0 * scenario.duration
        tolerated: set[str] = set()
        while True:
            if stop_requested.is_set():
                raise KeyboardInterrupt
            drain(executor, recorder, 0.0)
            wall = time.monotonic() - started
            progress.show(data, wall)
            ended = group.exited()
            if any(name == 'world_sim' and rc == 0 for name, rc in ended):
                drain(executor, recorder, 0.3)  # what the last steps sent
                dead = [(n, rc) for n, rc in ended if n != 'world_sim' and n not in tolerated]
                if not dead:
                    break
            failed = [(n, rc) for n, rc in ended if not (n == 'world_sim' and rc == 0)
                      and n not in tolerated]
            if args.tolerate_slave_death:
                for name, rc in failed:
                    if name.startswith('slave_'):
                        sim = data.last_status.get('sim_time', 0.0)
                        events.append({'event': 'node_died', 'node': name, 'exit_code': rc,
                                       'sim_time': sim, 'wall_time': wall})
                        tolerated.add(name)
                        progress.done()
                        print(f'experiment: {name} died (exit code {rc}) at t = {sim:.2f} s; '
                              'continuing without it', file=sys.stderr)
                failed = [(n, rc) for n, rc in failed if n not in tolerated]
            if failed:
                name, rc = failed[0]
                sim = data.last_status.get('sim_time', 0.0)
                events.append({'event': 'node_died', 'node': name, 'exit_code': rc,
                               'sim_time': sim, 'wall_time': wall})
                code = EXIT_NODE_DIED
                reason = f'node {name} died (exit code {rc}) at t = {sim:.2f} s'
                tail = group.tail(name)
                progress.done()
                suffix = f'; its log ends:\n{tail}' if tail else ''
                print(f'experiment: error: {reason}{suffix}', file=sys.stderr)
                break
            if wall > limit:
                code, reason = EXIT_NODE_DIED, f'timed out after {limit:g} s wall time'
                progress.done()
                print(f'experiment: error: {reason}', file=sys.stderr)
                break
    except KeyboardInterrupt:
        code, reason = EXIT_INTERRUPTED, 'interrupted (Ctrl-C)'
        events.append({'event': 'interrupted', 'wall_time': time.monotonic() - started})
        progress.done()
        print('experiment: interrupted; stopping the nodes and saving what was recorded',
              file=sys.stderr)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        group.stop()
        if recorder is not None:
            executor.remove_node(recorder)
            recorder.destroy_node()
        date_deaths(events, data)
        bag.add_metadata('events', {'json': json.dumps(events), 'reason': reason})
        bag.close()
        rclpy.try_shutdown(context=context)
    progress.show(data, time.monotonic() - started, force=True)
    progress.done()
    return finish(out, scenario, design, data, events, args, code, reason,
                  time.monotonic() - started)


def date_deaths(events: list[dict[str, Any]], data: RunData) -> None:
    """A dead slave's time is the last step it answered; the runner's live view of the sim time
    when it noticed (kept as ``noticed_at_sim_time``) can lag behind the world."""
    for event in events:
        if event['event'] == 'node_died' and event['node'].startswith('slave_'):
            last = data.last_step.get(int(event['node'].split('_')[1]) - 1)
            if last is not None:
                event['noticed_at_sim_time'] = event['sim_time']
                event['sim_time'] = last


def finish(out: Path, scenario: Scenario, design: Design, data: RunData,
           events: list[dict[str, Any]], args: argparse.Namespace, code: int, reason: str,
           wall: float) -> int:
    """Write metrics.json and the plots; print where the results are."""
    result = metrics(data, design)
    result.update({'controller': args.controller, 'mode': args.mode, 'wall_time': wall,
                   'complete': code == 0, 'end_reason': reason, 'events': events,
                   'scenario': scenario.name, 'design': design.to_dict(),
                   'faults': {'relay_drop_probability': args.relay_drop,
                              'relay_delay_steps': args.relay_delay or 0,
                              'fault_seed': args.fault_seed},
                   'design_relay_delay_steps': design.relay_delay_steps,
                   'design_compute_delay_steps': design.compute_delay_steps})
    (out / 'metrics.json').write_text(json.dumps(json_safe(result), indent=1))
    figures = []
    if result.get('samples', 0) > 1 and not args.no_plots:
        from .plots import plot_run
        figures = plot_run(data.series(), scenario, design, out,
                           f'{scenario.name} ({args.controller})')
    rate = result.get('control_rate_median_hz')
    if args.mode == 'realtime' and rate is not None and \
            rate < OVERLOAD_FRACTION * result['nominal_control_rate_hz']:
        print(f'experiment: warning: overloaded: the slaves computed at {rate:.3g} Hz (median) '
              f'instead of {result["nominal_control_rate_hz"]:g} Hz; this realtime run does not '
              'show the law at its design period (lockstep does)', file=sys.stderr)
    if result.get('samples', 0):
        deaths = [e for e in events if e['event'] == 'node_died']
        if deaths and code == 0:
            died = [f"{e['node']} at t = {e['sim_time']:.2f} s" for e in deaths]
            print('nodes that died: ' + ', '.join(died))
        reports = [f"{e['reporter']}: {e['neighbour']} {e['status']} at t = {e['sim_time']:.2f} s"
                   for e in result['neighbour_reports']]
        if reports:
            shown = reports[:10] + ([f'... {len(reports) - 10} more in metrics.json']
                                    if len(reports) > 10 else [])
            print('neighbours reported: ' + '; '.join(shown))
        kept = 'every link kept' if result['connectivity_preserved'] else \
            f'{sum(link["broken"] for link in result["links"])} link(s) broken'
        print(f'{scenario.name} [{args.controller}, {args.mode}]: {kept}; max link '
              f'{result["max_link_distance"]:.4f} m (r = {scenario.radius:g}); swarm moved '
              f'{result["centroid_displacement_along_f"]:.3f} m along f; final sync error '
              f'{result["sync_error_final"]:.2e} m; {result["missed_steps"]} missed steps; '
              f'{result["sim_time"]:.2f} s simulated in {wall:.1f} s')
    print(f'results in {out}/: run.mcap, metrics.json, design.json'
          + (', ' + ', '.join(p.name for p in figures) if figures else ''))
    return code


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--out', required=True, help='output directory')
    parser.add_argument('--controller', choices=CONTROLLERS, default='tree_connectivity')
    parser.add_argument('--mode', choices=topics.CLOCK_MODES, default='lockstep')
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
    parser.add_argument('--tolerate-slave-death', action='store_true',
                        help='a slave that dies is recorded and the run goes on without it '
                        '(the world applies zero force for it); default: stop the run')
    args = parser.parse_args(argv)
    try:
        return run(args)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == '__main__':
    sys.exit(main())

"""The end of a run: metrics.json, the figures and the console summary."""

from __future__ import annotations

import json
import math
from pathlib import Path
import sys
from typing import Any, Mapping, TYPE_CHECKING

import numpy as np
from swarm_teleop_core import topics
from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.following import run_follow_speed
from swarm_teleop_core.metrics import body_link_summary, definitions
from swarm_teleop_core.scenario import Scenario

from .bag import read_messages
from .latency_cache import record
from .recorded_topics import GROUND_TRUTH
from .rundata import metrics, RunData
from .runconfig import RunConfig

if TYPE_CHECKING:
    from .hosts import HostNetwork

OVERLOAD_FRACTION = 0.8  # realtime: warn below this share of the nominal control rate
PACKAGES = ('numpy', 'scipy', 'mujoco', 'mcap', 'matplotlib')


def provenance() -> dict[str, Any]:
    """What produced a run: date, command, source commit (when run from a git checkout),
    Python and package versions."""
    import datetime
    from importlib import metadata
    import platform
    import subprocess
    commit = None
    try:
        done = subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True, text=True,
                              timeout=5, cwd=Path(__file__).resolve().parent)
        if done.returncode == 0:
            commit = done.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {'date': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
            'command': sys.argv, 'commit': commit, 'python': platform.python_version(),
            'packages': versions}


def plant_report(out: Path, scenario: Scenario, config: RunConfig,
                 data: RunData) -> dict[str, Any]:
    """What ran the swarm, and for an emulated plant the bodies' links by ground truth (the
    emulator's, never read by the control path); for a non-simulated plant the age of the
    states when they reached the network (motion capture + bridge) and the input delay the
    design covered."""
    out_: dict[str, Any] = {'plant': config.plant}
    if config.plant == 'sim':
        return out_
    status = data.last_status
    out_.update({'state_age_median_ms': status.get('latency_median_ms', math.nan),
                 'state_age_p99_ms': status.get('latency_p99_ms', math.nan),
                 'design_input_delay_steps': config.compute_delay_steps,
                 'design_input_delay_s': config.compute_delay_steps * scenario.period,
                 'design_sampling_s': config.input_delay_parts.get('sampling', math.nan)})
    if config.plant == 'emulated':
        t, centres = [], []
        for _topic, _type, _wall, msg in read_messages(out / 'run.mcap', {GROUND_TRUTH}):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if data.before_end(stamp):  # until the run's end, dated from its start
                t.append((stamp - data.start_ns) * 1e-9)
                centres.append([(p.position.x, p.position.y) for p in msg.poses])
        t_gt, centres_gt = np.array(t), np.array(centres)
        out_['ground_truth'] = body_link_summary(t_gt, centres_gt, scenario.tree,
                                                 scenario.comm_radius)
        out_['ground_truth']['follow_speed'] = _follow_speed(
            out / 'run.mcap', t_gt, centres_gt, scenario.dim, data.start_ns * 1e-9)
    return out_


def _follow_speed(bag: Path, t: np.ndarray, centres: np.ndarray, dim: int,
                  start: float = 0.0) -> float:
    """The follow speed (``following.run_follow_speed``) of the bodies' centroid by ground
    truth, under the operator's force as recorded (held between its messages); ``t`` counts
    from ``start`` on the stamps' clock [s]."""
    stamps, forces = [], []
    for _topic, _type, _wall, msg in read_messages(bag, {topics.OPERATOR_FORCE}):
        stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - start)
        forces.append([msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z][:dim])
    if not stamps or len(t) < 2:
        return math.nan
    order = np.argsort(stamps)
    stamps_, forces_ = np.array(stamps)[order], np.array(forces)[order]
    k = np.searchsorted(stamps_, t, side='right') - 1
    held = np.where((k >= 0)[:, None], forces_[np.clip(k, 0, None)], 0.0)
    return run_follow_speed(t, centres, held)


EXIT_LATENCY = 1  # --on-latency fail: the run measured more latency than its design covered


def latency_report(config: RunConfig, design: Design, result: Mapping[str, Any],
                   data: RunData) -> dict[str, Any] | None:
    """metrics.json's ``latency``: the pose -> force latency the design covered (and where the
    figure came from), the input delay it was designed for, and what the run measured
    (the world's meter in the simulator, the recorder's state -> force arrivals on a plant);
    ``exceeded`` when the run's p99 is above what was covered. Realtime only."""
    if config.mode != 'realtime':
        return None
    if config.plant == 'sim':
        p99, median = result.get('latency_p99_ms'), result.get('latency_median_ms')
    else:
        answers = data.answer_latencies()
        values = np.concatenate(list(answers.values())) if answers else np.zeros(0)
        p99 = float(np.percentile(values, 99)) if values.size else None
        median = float(np.median(values)) if values.size else None
    p99 = p99 if p99 is not None and math.isfinite(p99) else None
    median = median if median is not None and math.isfinite(median) else None
    covered = config.design_latency
    covered_ms = 1e3 * float(covered['covered_s'])
    return {'source': covered['source'], 'design_p99_ms': 1e3 * float(covered['p99_s']),
            'measured_runs': covered['runs'], 'covered_ms': covered_ms,
            'input_delay_periods': design.compute_delay_steps,
            'input_delay_s': design.compute_delay_steps * config.scenario.period,
            'input_delay_parts_s': config.input_delay_parts,
            'not_covered_s': config.uncovered_delay_parts,
            'expected_real_time_factor': config.expected_real_time_factor,
            'run_p99_ms': p99, 'run_median_ms': median,
            'exceeded': p99 is not None and p99 > covered_ms}


def _latency_line(latency: Mapping[str, Any]) -> str:
    """The summary's latency line: what the run measured against what its design covered."""
    run = 'not measured' if latency['run_p99_ms'] is None else \
        f"p99 {latency['run_p99_ms']:.1f} ms (median {latency['run_median_ms']:.1f} ms)"
    source = {'measured': f"measured {latency['design_p99_ms']:.1f} ms on this host "
                          f"({latency['measured_runs']} run(s)) with the margin",
              'declared': f"--latency {latency['design_p99_ms']:.1f} ms with the margin",
              'assumed': 'assumed (not measured for this host and layout yet; '
                         '--calibrate SECONDS measures it)'}[latency['source']]
    delay = f"; designed for an input delay of {latency['input_delay_periods']:.3g} periods " \
        f"({1e3 * latency['input_delay_s']:.1f} ms)" if latency['input_delay_parts_s'] else ''
    return (f"latency: pose -> force {run}; the design covered {latency['covered_ms']:.1f} ms, "
            f"{source}{delay}")


def report(out: Path, scenario: Scenario, design: Design, data: RunData,
           events: list[dict[str, Any]], config: RunConfig, code: int, reason: str,
           wall: float, usage: dict[str, dict[str, float]] | None = None,
           hosts: dict[str, Any] | None = None,
           startup: dict[str, Any] | None = None) -> int:
    """Write metrics.json and the plots; print the summary and where the results are."""
    events = data.run_events(events)  # a plant's run clock: dated from the start signal
    result = metrics(data, design)
    result.update({'controller': config.controller, 'mode': config.mode,
                   'input_mode': config.input_mode,
                   'drive': config.drive, 'wall_time': wall, 'namespace': config.namespace,
                   'complete': code == 0, 'end_reason': reason, 'events': events,
                   'scenario': scenario.name, 'design': design.to_dict(),
                   'faults': {'relay_drop_probability': config.relay_drop,
                              'relay_delay_steps': config.relay_delay_steps,
                              'fault_seed': config.fault_seed},
                   'design_relay_delay_steps': design.relay_delay_steps,
                   'design_compute_delay_steps': design.compute_delay_steps,
                   'design_late_fraction_covered': design.late_fraction_covered,
                   'processes': usage or {},
                   'memory_total_mib': sum(u.get('peak_rss_mib', 0.0)
                                           for u in (usage or {}).values()),
                   'runtime': {'executor': config.executor,
                               'slaves_per_process': config.slaves_per_process,
                               'monitor_every': config.monitor_every,
                               'on_overload': config.on_overload,
                               'rt_priority': config.rt_priority},
                   'provenance': provenance(), 'definitions': definitions(scenario.unit)})
    if hosts is not None:
        result['hosts'] = hosts
    if startup is not None:  # the middleware, and how long discovery took
        result['startup'] = startup
    result['plant'] = plant_report(out, scenario, config, data)
    latency = latency_report(config, design, result, data)
    if latency is not None:
        result['latency'] = latency
        if latency['run_p99_ms'] is not None:
            record(config.latency_layout, latency['run_p99_ms'], latency['run_median_ms'],
                   str(out))
        if latency['exceeded'] and config.on_latency == 'fail' and code == 0:
            code, reason = EXIT_LATENCY, (f"the run's pose -> force p99 "
                                          f"{latency['run_p99_ms']:.1f} ms exceeded the "
                                          f"{latency['covered_ms']:.1f} ms its design covered")
            result.update({'complete': False, 'end_reason': reason})
    (out / 'metrics.json').write_text(json.dumps(jsonable(result), indent=1))
    figures = []
    if result.get('samples', 0) > 1 and not config.no_plots:
        from .plots import plot_run
        figures = plot_run(data.series(), scenario, design, out,
                           f'{scenario.name} ({config.controller})')
    rate = result.get('control_rate_median_hz')
    changes = result.get('real_time_factor_changes') or []
    if config.mode == 'realtime' and changes:
        lowest = min(c['to'] for c in changes)
        print(f'experiment: note: overloaded: the world slowed down {len(changes)} time(s), '
              f'to a real-time factor of {lowest:.3g} at the lowest, so that the forces '
              'came in time (on_overload slow; the changes are in metrics.json)',
              file=sys.stderr)
    elif config.mode == 'realtime' and rate is not None and \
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
        u = scenario.unit  # the model's: m, or rad for joint-space arms
        print(f'{scenario.name} [{config.controller}, {config.mode}]: {kept}; max link '
              f'{result["max_link_distance"]:.4f} {u} (r = {scenario.radius:g} {u}); swarm moved '
              f'{result["centroid_displacement_along_f"]:.3f} {u} along f; final sync error '
              f'{result["sync_error_final"]:.2e} {u}; {result["missed_steps"]} missed steps; '
              f'{result["sim_time"]:.2f} s simulated in {wall:.1f} s')
    if latency is not None:
        print(_latency_line(latency))
        if latency['exceeded']:
            print(f"experiment: {'error' if config.on_latency == 'fail' else 'warning'}: the "
                  f"run's pose -> force p99 {latency['run_p99_ms']:.1f} ms exceeded the "
                  f"{latency['covered_ms']:.1f} ms its design covered: outside what it was "
                  'validated for (the next run of this layout designs for it)', file=sys.stderr)
    print(f'results in {out}/: run.mcap, metrics.json, design.json'
          + (', ' + ', '.join(p.name for p in figures) if figures else ''))
    return code


def hosts_report(network: HostNetwork, nodes: Mapping[int, list[str]],
                 hosts: Mapping[int, tuple[int, ...]], traffic: dict[int, dict[str, int]],
                 latencies: dict[int, Any]) -> dict[str, Any]:
    """metrics.json's ``hosts``: per host its namespace, address, processes and slaves, the
    traffic through its interface and the pose -> force latency of its slaves."""
    import numpy as np
    result = {}
    for host in network.hosts:
        ids = list(hosts.get(host.index, ()))
        samples = [latencies[i - 1] for i in ids if i - 1 in latencies]
        values = np.concatenate(samples) if samples else np.zeros(0)
        result[str(host.index)] = {
            **host.to_dict(), 'nodes': nodes.get(host.index, []), 'slaves': ids,
            **traffic.get(host.index, {}),
            'latency_median_ms': float(np.median(values)) if values.size else None,
            'latency_p99_ms': float(np.percentile(values, 99)) if values.size else None}
    return result

"""The end of a run: metrics.json, the figures and the console summary."""

from __future__ import annotations

import json
from pathlib import Path
import sys
from typing import Any, Mapping, TYPE_CHECKING

from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.metrics import definitions
from swarm_teleop_core.scenario import Scenario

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


def report(out: Path, scenario: Scenario, design: Design, data: RunData,
           events: list[dict[str, Any]], config: RunConfig, code: int, reason: str,
           wall: float, usage: dict[str, dict[str, float]] | None = None,
           hosts: dict[str, Any] | None = None) -> int:
    """Write metrics.json and the plots; print the summary and where the results are."""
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

"""The end of a run: metrics.json, the figures and the console summary."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import Any

from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.metrics import DEFINITIONS
from swarm_teleop_core.scenario import Scenario

from .drive import BRIDGE_MODES
from .rundata import metrics, RunData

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
           events: list[dict[str, Any]], args: argparse.Namespace, code: int, reason: str,
           wall: float, usage: dict[str, dict[str, float]] | None = None,
           hosts: dict[str, Any] | None = None) -> int:
    """Write metrics.json and the plots; print the summary and where the results are."""
    result = metrics(data, design)
    result.update({'controller': args.controller, 'mode': args.mode,
                   'input_mode': BRIDGE_MODES.get(getattr(args, 'drive', None), 'profile'),
                   'drive': getattr(args, 'drive', None), 'wall_time': wall,
                   'namespace': getattr(args, 'namespace', '/'),
                   'complete': code == 0, 'end_reason': reason, 'events': events,
                   'scenario': scenario.name, 'design': design.to_dict(),
                   'faults': {'relay_drop_probability': args.relay_drop,
                              'relay_delay_steps': args.relay_delay or 0,
                              'fault_seed': args.fault_seed},
                   'design_relay_delay_steps': design.relay_delay_steps,
                   'design_compute_delay_steps': design.compute_delay_steps,
                   'processes': usage or {},
                   'memory_total_mib': sum(u.get('peak_rss_mib', 0.0)
                                           for u in (usage or {}).values()),
                   'runtime': {'executor': getattr(args, 'executor', None),
                               'slaves_per_process': getattr(args, 'slaves_per_process', None),
                               'monitor_every': getattr(args, 'monitor_every', 1),
                               'on_overload': getattr(args, 'on_overload', None),
                               'rt_priority': getattr(args, 'rt_priority', 0)},
                   'provenance': provenance(), 'definitions': DEFINITIONS})
    if hosts is not None:
        result['hosts'] = hosts
    (out / 'metrics.json').write_text(json.dumps(jsonable(result), indent=1))
    figures = []
    if result.get('samples', 0) > 1 and not args.no_plots:
        from .plots import plot_run
        figures = plot_run(data.series(), scenario, design, out,
                           f'{scenario.name} ({args.controller})')
    rate = result.get('control_rate_median_hz')
    changes = result.get('real_time_factor_changes') or []
    if args.mode == 'realtime' and changes:
        lowest = min(c['to'] for c in changes)
        print(f'experiment: note: overloaded: the world slowed down {len(changes)} time(s), '
              f'to a real-time factor of {lowest:.3g} at the lowest, so that the forces '
              'came in time (on_overload slow; the changes are in metrics.json)',
              file=sys.stderr)
    elif args.mode == 'realtime' and rate is not None and \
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

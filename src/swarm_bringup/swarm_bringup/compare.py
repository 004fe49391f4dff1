"""``compare RUN ... --out DIR``: several runs (controllers, designs, faults) in one figure.

Each RUN is a run directory (with ``run.mcap``) or a bag. The runs are read from their bags
alone (scenario and design from the metadata). Writes ``comparison.png/.svg/.pdf`` with the
largest tree-link length against r, the centroid's displacement along the operator force and
the largest K_i(t), and ``comparison.json`` and a table of the headline metrics.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np
from swarm_teleop_core.cli.common import friendly_errors
from swarm_teleop_core.design import jsonable
from swarm_teleop_core.errors import ScenarioError
from swarm_teleop_core.metrics import link_lengths, push_direction

from .run_files import output_folder
from .rundata import load_recorded_run, metrics, recorded_run_config, run_fields


def _bag_of(run: str) -> tuple[Path, str]:
    """(bag path, label): the label is the run's name and controller, from the bag's own
    record of what ran (or, for older bags, from the metrics.json next to it)."""
    path = Path(run)
    bag = path / 'run.mcap' if path.is_dir() else path
    label = path.name if path.is_dir() else path.parent.name or path.stem
    if not bag.is_file():
        raise ScenarioError(run, '', 'neither a run directory with run.mcap nor a bag')
    try:
        config = recorded_run_config(bag)
    except Exception:  # unreadable: load_recorded_run below says why, naming the file
        config = {}
    controller = config.get('controller')
    saved = bag.parent / 'metrics.json'
    if controller is None and saved.is_file():
        try:
            controller = json.loads(saved.read_text()).get('controller')
        except json.JSONDecodeError:
            pass
    # what ran: the controller, the clock mode and the driving device (or force profile)
    how = [w for w in (controller if controller and controller not in label else None,
                       config.get('clock_mode'),
                       config.get('drive') and f"drive {config['drive']}") if w]
    if how:
        label = f'{label} ({", ".join(how)})'
    return bag, label


def curves(series: dict[str, np.ndarray], scenario) -> dict[str, np.ndarray]:
    """The compared signals of one run: max link length, displacement along f, max K_i."""
    x = series['x']
    direction = push_direction(series['f'])
    centroid = x.mean(axis=1)
    gains = series['K']
    return {'t': series['t'],
            'max_link': np.nanmax(link_lengths(x, scenario.tree), axis=1),
            'along_f': (centroid - centroid[0]) @ direction,
            'max_K': np.where(np.isfinite(gains).any(axis=1),
                              np.nanmax(np.where(np.isfinite(gains), gains, -np.inf), axis=1),
                              np.nan)}


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='compare', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('runs', nargs='+', help='run directories or run.mcap files')
    parser.add_argument('--out', required=True, help='directory for the figure and the table')
    args = parser.parse_args(argv)
    with output_folder(Path(args.out)) as out:
        return _compare(args.runs, out)


def _compare(runs: list[str], out: Path) -> int:
    """Read every run, then write the figure and the table into ``out``."""
    rows, drawn = [], []
    radius = None
    unit = None
    for run in runs:
        bag, label = _bag_of(run)
        scenario, design, data = load_recorded_run(bag)
        series = data.series()
        if len(series['t']) < 2:
            raise ScenarioError(str(bag), '', 'fewer than two recorded steps to compare')
        radius = scenario.radius if radius is None else radius
        unit = scenario.unit if unit is None else unit
        m = metrics(data, design)
        rows.append({'run': label, 'bag': str(bag), 'scenario': scenario.name,
                     **run_fields(recorded_run_config(bag)),
                     'connectivity_preserved': m['connectivity_preserved'],
                     'max_link_distance': m['max_link_distance'], 'min_margin': m['min_margin'],
                     'centroid_displacement_along_f': m['centroid_displacement_along_f'],
                     'follow_speed': m['follow_speed'],
                     'sync_error_final': m['sync_error_final'], 'K_max': m['K_max']})
        drawn.append((label, curves(series, scenario)))
    scenarios = sorted({r['scenario'] for r in rows})
    if len(scenarios) > 1:
        print(f'compare: warning: the runs are of {len(scenarios)} different scenarios '
              f'({", ".join(scenarios)}): their curves share axes but not an experiment, and '
              f'r is drawn for the first run\'s (r = {radius:g})', file=sys.stderr)
    from .plots import comparison_figure
    figure = comparison_figure(drawn, radius, out, unit or 'm')
    (out / 'comparison.json').write_text(json.dumps(jsonable(rows), indent=1))
    u = unit or 'm'
    print(f'| run | scenario | mode | links kept | max link [{u}] | moved along f [{u}] | '
          f'follow speed [{u}/s] | final sync [{u}] | K max |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        k = f'{r["K_max"]:.4g}' if r['K_max'] is not None else '-'
        follow = f'{r["follow_speed"]:.3f}' if r['follow_speed'] is not None else '-'
        print(f'| {r["run"]} | {r["scenario"]} | {r.get("mode", "-")} | '
              f'{r["connectivity_preserved"]} | {r["max_link_distance"]:.4f} | '
              f'{r["centroid_displacement_along_f"]:.3f} | {follow} | '
              f'{r["sync_error_final"]:.2e} | {k} |')
    print(f'results in {out}/: {figure.name} (.svg, .pdf), comparison.json')
    return 0


if __name__ == '__main__':
    sys.exit(main())

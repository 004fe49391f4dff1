"""``replot RUN.mcap --out DIR``: every figure and metrics.json again, from the bag alone.

The bag carries the scenario (its YAML text) and the design (its JSON) as metadata, so nothing
else of the run is needed: a bag shared by a colleague can be re-analysed and re-drawn.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

from swarm_teleop_core.cli.common import friendly_errors
from swarm_teleop_core.design import jsonable
from swarm_teleop_core.metrics import DEFINITIONS

from .report import provenance
from .rundata import load_recorded_run, metrics, recorded_run_config, run_fields


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='replot', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', help='run.mcap written by the experiment runner')
    parser.add_argument('--out', required=True, help='directory for the figures and metrics')
    parser.add_argument('--title', default=None, help='figure title (default: the scenario)')
    args = parser.parse_args(argv)
    scenario, design, data = load_recorded_run(args.bag)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = recorded_run_config(args.bag)
    result = metrics(data, design)
    result.update({**run_fields(config), 'recomputed_from': str(args.bag),
                   'scenario': scenario.name,
                   'provenance': provenance(), 'definitions': DEFINITIONS})
    (out / 'metrics.json').write_text(json.dumps(jsonable(result), indent=1))
    figures = []
    if result.get('samples', 0) > 1:
        from .plots import plot_run
        what = ', '.join(config[k] for k in ('controller', 'clock_mode') if config.get(k))
        title = args.title or (f'{scenario.name} ({what})' if what else scenario.name)
        figures = plot_run(data.series(), scenario, design, out, title)
    print(f'{result.get("samples", 0)} samples from {args.bag}; results in {out}/: '
          f'metrics.json' + ''.join(f', {p.stem}.png/.svg/.pdf' for p in figures))
    return 0


if __name__ == '__main__':
    sys.exit(main())

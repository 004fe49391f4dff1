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
from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.metrics import definitions
from swarm_teleop_core.scenario import Scenario

from .report import provenance
from .run_files import output_folder
from .rundata import load_recorded_run, metrics, recorded_run_config, run_fields, RunData


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='replot', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', help='run.mcap written by the experiment runner')
    parser.add_argument('--out', required=True, help='directory for the figures and metrics')
    parser.add_argument('--title', default=None, help='figure title (default: the scenario)')
    args = parser.parse_args(argv)
    scenario, design, data = load_recorded_run(args.bag)
    with output_folder(Path(args.out)) as out:
        return _replot(args.bag, out, args.title, scenario, design, data)


def _replot(bag: str, out: Path, title: str | None, scenario: Scenario, design: Design,
            data: RunData) -> int:
    """metrics.json and the figures of one recorded run, into ``out``."""
    config = recorded_run_config(bag)
    result = metrics(data, design)
    result.update({**run_fields(config), 'recomputed_from': str(bag),
                   'scenario': scenario.name,
                   'provenance': provenance(), 'definitions': definitions(scenario.unit)})
    (out / 'metrics.json').write_text(json.dumps(jsonable(result), indent=1))
    figures = []
    if result.get('samples', 0) > 1:
        from .plots import plot_run
        what = ', '.join(config[k] for k in ('controller', 'clock_mode') if config.get(k))
        title = title or (f'{scenario.name} ({what})' if what else scenario.name)
        figures = plot_run(data.series(), scenario, design, out, title)
    print(f'{result.get("samples", 0)} samples from {bag}; results in {out}/: '
          f'metrics.json' + ''.join(f', {p.stem}.png/.svg/.pdf' for p in figures))
    return 0


if __name__ == '__main__':
    sys.exit(main())

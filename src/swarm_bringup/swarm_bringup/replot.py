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
from swarm_teleop_core.errors import ScenarioError
from swarm_teleop_core.metrics import DEFINITIONS
from swarm_teleop_core.scenario import parse_scenario
import yaml

from .bag import read_metadata
from .report import provenance
from .rundata import load_bag, metrics


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='replot', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', help='run.mcap written by the experiment runner')
    parser.add_argument('--out', required=True, help='directory for the figures and metrics')
    parser.add_argument('--title', default=None, help='figure title (default: the scenario)')
    args = parser.parse_args(argv)
    if not Path(args.bag).is_file():
        raise ScenarioError(args.bag, '', 'no such bag file')
    try:
        meta = read_metadata(args.bag)
    except Exception as exc:  # the mcap reader raises several kinds on a damaged file
        raise ScenarioError(args.bag, '', f'not a readable MCAP file ({exc})') from None
    if 'scenario' not in meta or 'design' not in meta:
        raise ScenarioError(args.bag, 'metadata', 'no scenario or design recorded in this bag '
                            '(was it written by the experiment runner?)')
    scenario = parse_scenario(yaml.safe_load(meta['scenario']['text']),
                              f'{args.bag} (recorded scenario)')
    design = Design.from_dict(json.loads(meta['design']['json']))
    data = load_bag(args.bag, scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = metrics(data, design)
    result.update({'recomputed_from': str(args.bag), 'scenario': scenario.name,
                   'provenance': provenance(), 'definitions': DEFINITIONS})
    (out / 'metrics.json').write_text(json.dumps(jsonable(result), indent=1))
    figures = []
    if result.get('samples', 0) > 1:
        from .plots import plot_run
        figures = plot_run(data.series(), scenario, design, out, args.title or scenario.name)
    print(f'{result.get("samples", 0)} samples from {args.bag}; results in {out}/: '
          f'metrics.json' + ''.join(f', {p.stem}.png/.svg/.pdf' for p in figures))
    return 0


if __name__ == '__main__':
    sys.exit(main())

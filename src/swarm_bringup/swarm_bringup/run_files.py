"""What a run reads and writes in its output folder: the design (made and checked), the
scenario copy and design.json the nodes read, and the refusal of a folder holding another
run."""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
import shutil
import sys
from typing import Iterator

from swarm_teleop_core import topics
from swarm_teleop_core.anytime import DEFAULT_BUDGET
from swarm_teleop_core.autodesign import design_for
from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.scenario import load_scenario, Scenario
from swarm_teleop_core.validation import Lateness


def prepare_design(scenario: Scenario, force: bool, compute_delay: float = 0,
                   lateness: Lateness | None = None, driven: bool = False,
                   budget: float = DEFAULT_BUDGET) -> Design:
    """The design to run, validated for relays ``scenario.relay_delay_steps`` periods late and
    the force ``compute_delay`` periods late (from the design cache when it holds it; a driven
    session's design does not depend on the profile or duration: ``autodesign.driven_scenario``).
    Refused unless ``force``: a design whose sampled run at the period lost a link (explicit
    parameters, or an auto search that found no stable pick). A design Theorem 1 rejects has
    no gains and cannot run at all."""
    design, where = design_for(scenario, compute_delay=compute_delay, lateness=lateness,
                               budget=budget, driven=driven, progress=sys.stderr)
    follow = (design.following or {}).get('follow_speed')
    print(f'design: {where}', flush=True)
    if design.feasible:
        print(f'design: follow speed {follow:.3g} {scenario.unit}/s at f_bar'
              + (' (designed for a driven session: whatever the profile and --duration)'
                 if driven else '') if follow is not None and math.isfinite(follow) else
              'design: follow speed: none measured', flush=True)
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
    return design.replace(forced=why)


@contextlib.contextmanager
def output_folder(out: Path) -> Iterator[Path]:
    """``out`` made (with its parents) for a command's results; when the command fails (any
    exception, Ctrl-C included), every folder this made is removed again, with what was
    written into it, so a failed command leaves nothing behind. A folder that was there
    before is kept."""
    out = Path(out)
    missing = []
    for folder in (out, *out.parents):
        if folder.exists():
            break
        missing.append(folder)
    out.mkdir(parents=True, exist_ok=True)
    try:
        yield out
    except BaseException:
        if missing:
            shutil.rmtree(missing[-1], ignore_errors=True)
        raise


# what a run writes into its --out folder (besides the scenario copy and the logs folder)
RUN_OUTPUTS = ('run.mcap', 'metrics.json', 'design.json', 'foxglove_layout.json',
               'ros_teardown_blocked.txt')


def finished_run(out: Path) -> str | None:
    """How the run in ``out`` ended when it is a complete one (its metrics.json says
    ``complete``), else None: a run that failed, was interrupted or never got to its
    metrics."""
    try:
        saved = json.loads((out / 'metrics.json').read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(saved, dict) or saved.get('complete') is not True:
        return None
    return str(saved.get('end_reason', 'complete'))


def prepare_output(out: Path, overwrite: bool) -> None:
    """Refuse a folder that holds another complete run (its bag next to new figures would
    mislead), unless ``overwrite``; the outputs of an incomplete one (failed, interrupted,
    no metrics) are replaced without asking, saying so. Only a run's outputs are removed."""
    from .plots import FORMATS, RUN_FIGURES
    figures = [f'{name}.{ext}' for name in RUN_FIGURES for ext in FORMATS]
    found = [name for name in (*RUN_OUTPUTS, *figures) if (out / name).exists()]
    if not found:
        return
    complete = finished_run(out) is not None
    if not complete and not overwrite:
        print(f'experiment: --out {out}: replacing an incomplete run (no complete '
              'metrics.json)', flush=True)
    elif not overwrite:
        shown = ', '.join(found[:3]) + (f' and {len(found) - 3} more' if len(found) > 3 else '')
        raise SwarmTeleopError(f'--out {out}: holds another run ({shown}); give another folder, '
                               'or --overwrite to replace that run')
    for name in found:
        (out / name).unlink()
    if (out / 'logs').is_dir():
        shutil.rmtree(out / 'logs')


def write_inputs(out: Path, scenario_file: str, design: Design,
                 scenario: Scenario | None = None, namespace: str = topics.ROOT) -> Path:
    """design.json and a copy of the scenario in ``out`` (what the nodes read); with the
    period the design chose when it differs from the file's."""
    (out / 'design.json').write_text(json.dumps(jsonable(design.to_dict()), indent=1))
    try:
        from .layout import layout_json
        (out / 'foxglove_layout.json').write_text(layout_json(load_scenario(scenario_file),
                                                              namespace))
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

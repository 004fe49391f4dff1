"""A slave node refuses a design file made for another scenario (exit 2, one line naming the
file and the field)."""

from __future__ import annotations

import json

from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.design_cache import scenario_signature
from swarm_teleop_core.scenario import parse_scenario

from .harness import TWO_SLAVES, write_scenario

PICK = {'rho': 0.03, 'sigma': 1.0, 'eta': 0.3, 'gamma': 0.3, 'zeta': 0.3, 'Gamma': 1000.0,
        'B': 30.0}


def _design_file(tmp_path, data, name):
    scenario = parse_scenario(data)
    design = theorem1_design(scenario, HeuristicParameters.from_mapping(PICK, 2))
    design = design.replace(made_for=scenario_signature(scenario))
    path = tmp_path / name
    path.write_text(json.dumps(design.to_dict()))
    return path


def test_a_slave_refuses_a_design_for_another_radius_or_masses(system, tmp_path) -> None:
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    other_radius = _design_file(tmp_path, dict(TWO_SLAVES, radius=1.5), 'radius.json')
    slaves = [dict(TWO_SLAVES['slaves'][0], mass=3.0), TWO_SLAVES['slaves'][1]]
    other_masses = _design_file(tmp_path, dict(TWO_SLAVES, slaves=slaves), 'masses.json')
    system.start('slave_a', 'swarm_slave_node', 'slave', slave_id=1,
                 scenario_file=str(scenario), design_file=str(other_radius))
    system.start('slave_b', 'swarm_slave_node', 'slave', slave_id=2,
                 scenario_file=str(scenario), design_file=str(other_masses))
    for node, name, message in (
            (system.group.nodes[0], 'slave_a',
             f'{other_radius}: r: design is for r = 1.5, the scenario {scenario} has 1'),
            (system.group.nodes[1], 'slave_b',
             f'{other_masses}: scenario.masses: design is for the masses [3, 2], the '
             f'scenario {scenario} has [1, 2]')):
        assert node.popen.wait(timeout=60) == 2
        log = system.group.tail(name, 5)
        assert message in log and 'Traceback' not in log, log

"""Planar-arm swarms through the real multi-process system (world_sim with MuJoCo hinge chains,
one slave node per arm talking sensor_msgs/JointState, the master bridge, the recorder) in
lockstep."""

from __future__ import annotations

import json
import os
import subprocess

from mcap.reader import make_reader
import numpy as np
import pytest
from swarm_bringup.processes import executable, ros_environment
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.design import load_design_file
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.simulate import simulate

from .harness import fresh_domain_id, ROOT


@pytest.mark.parametrize('name, duration', [('arms_2link', 8.0), ('arms_3link', 6.0)])
def test_an_arm_swarm_keeps_every_link_under_a_sustained_f_bar_push_and_ends_where_the_offline_plant_does(  # noqa: E501
        tmp_path, name, duration) -> None:
    """The profile pushes arm 1 at |f| = f_bar for the whole run (arms_2link: 6 s of 8, then
    released); the final joint angles equal those of the offline simulator stepping the
    analytic EL plant (RK4) with the runner's design: the world's MuJoCo RK4 and the analytic
    model are the same plant."""
    path = ROOT / 'config' / 'scenarios' / f'{name}.yaml'
    scenario = load_scenario(path)
    assert max(np.linalg.norm(seg.force) for seg in scenario.profile) == \
        pytest.approx(scenario.f_bar)
    out = tmp_path / 'run'
    domain = fresh_domain_id()
    done = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), str(path), '--out', str(out),
         '--domain-id', str(domain), '--no-plots', '--duration', str(duration)],
        capture_output=True, text=True, timeout=600,
        env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    m = json.loads((out / 'metrics.json').read_text())
    assert m['connectivity_preserved'] and m['max_link_distance'] < scenario.radius
    assert all(not link['broken'] for link in m['links'])
    assert m['missed_steps'] == 0 and m['sim_time'] == duration
    assert m['centroid_displacement_along_f'] > 0.1  # the arms followed the torque
    with open(out / 'run.mcap', 'rb') as bag:  # the arms' interfaces are JointState
        summary = make_reader(bag).get_summary()
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    joint_state = 'sensor_msgs/msg/JointState'
    for k in range(1, scenario.n_slaves + 1):
        assert types[f'/slave_{k}/joint_states'] == types[f'/slave_{k}/joint_command'] == \
            joint_state
        assert f'/slave_{k}/odom' not in types and f'/slave_{k}/cmd_force' not in types
    assert types['/slave_2/neighbours/slave_1/joint_states'] == joint_state
    design = load_design_file(str(out / 'design.json'))
    offline = simulate(scenario, swarm_controller('tree_connectivity', design, scenario.tree,
                                                  scenario.positions), duration=duration)
    assert np.allclose(np.array(m['final_positions']), offline.x[-1], rtol=0, atol=1e-9)


def test_the_runner_runs_an_arm_swarm_at_the_shorter_period_its_design_chose(tmp_path) -> None:
    import yaml

    from ..unit.test_el_plant import _three_link_at
    path = tmp_path / 'arms_at_20ms.yaml'
    path.write_text(yaml.safe_dump(_three_link_at(0.02)))
    out = tmp_path / 'run'
    domain = fresh_domain_id()
    done = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), str(path), '--out', str(out),
         '--domain-id', str(domain), '--no-plots', '--duration', '2'],
        capture_output=True, text=True, timeout=600,
        env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    assert 'the design shortened the period to h = 0.01 s' in done.stdout
    assert load_scenario(out / 'scenario.yaml').period == 0.01  # what the nodes ran
    m = json.loads((out / 'metrics.json').read_text())
    assert m['samples'] == 201 and m['connectivity_preserved'] and m['missed_steps'] == 0

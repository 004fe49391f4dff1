"""The whole distributed system: graph introspection, determinism, the default closed loop."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
from swarm_bringup.processes import executable, ros_environment
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario
import yaml

from .harness import DEFAULT_SCENARIO, fresh_domain_id, run_experiment

# every node's; /clock is not here: slaves run as the runner starts them, without use_sim_time
INFRASTRUCTURE = {'/parameter_events'}


@pytest.mark.parametrize('composed', [False, True], ids=['process_per_slave', 'slave_groups'])
def test_each_slave_subscribes_to_exactly_its_own_state_and_neighbours(system, tmp_path,
                                                                       composed):
    """Also when composed: slaves 1-4 in one slave_group process, 5-6 in another, each
    still its own node with its own name and neighbour-only subscriptions (and, in lockstep,
    its own topic of relay-drop notices: one per slave, not per link)."""
    scenario = load_scenario(DEFAULT_SCENARIO)
    design = tmp_path / 'design.json'
    out = subprocess.run([str(executable('swarm_teleop_core', 'design')), str(DEFAULT_SCENARIO),
                          '--json'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    design.write_text(out.stdout)
    if composed:
        for ids in ('1-4', '5-6'):
            system.start(f'slaves_{ids}', 'swarm_slave_node', 'slave_group', '--slaves', ids,
                         scenario_file=str(DEFAULT_SCENARIO), design_file=str(design))
    else:
        for i in range(1, scenario.n_slaves + 1):
            system.start(f'slave_{i}', 'swarm_slave_node', 'slave', slave_id=i,
                         scenario_file=str(DEFAULT_SCENARIO), design_file=str(design))
    node = system.probe.node
    expected = {}
    for i in range(scenario.n_slaves):
        wanted = {topics.odom(i + 1), topics.relay_drops(i + 1)} | {
            topics.relay(i + 1, j + 1) for j in scenario.tree.neighbours[i]}
        expected[topics.slave_name(i + 1)] = {topics.resolve('/', t) for t in wanted}
    seen: dict[str, set[str]] = {}

    def graph_settled() -> bool:
        names = set(node.get_node_names())
        for name in expected:
            if name not in names:
                return False
            subs = node.get_subscriber_names_and_types_by_node(name, '/')
            seen[name] = {topic for topic, _ in subs} - INFRASTRUCTURE
            pubs = {topic for topic, _ in node.get_publisher_names_and_types_by_node(name, '/')}
            if not {topics.resolve('/', topics.cmd_force(int(name.split('_')[1])))} <= pubs:
                return False
        return all(seen.get(n) == expected[n] for n in expected)

    try:
        system.probe.spin_until(graph_settled, 60, 'every slave to subscribe to its topics',
                                system.group)
    except AssertionError:
        raise AssertionError(f'subscriptions seen {seen}, expected {expected}') from None


def test_lockstep_runs_are_deterministic(tmp_path) -> None:
    first = run_experiment(tmp_path / 'a', '--no-plots', duration=3.0)
    second = run_experiment(tmp_path / 'b', '--no-plots', duration=3.0)
    assert first['samples'] == second['samples'] == 151
    assert first['final_positions'] == second['final_positions']  # bit for bit
    assert first['missed_steps'] == second['missed_steps'] == 0


def test_composed_and_per_process_lockstep_runs_are_bit_identical(tmp_path) -> None:
    runs = {k: run_experiment(tmp_path / f'k{k}', '--no-plots', '--slaves-per-process',
                              str(k), duration=2.0) for k in (1, 4)}
    one, four = runs[1], runs[4]
    assert one['runtime']['slaves_per_process'] == 1 and four['runtime']['slaves_per_process'] == 4
    assert set(one['processes']) >= {f'slave_{i}' for i in range(1, 7)}
    assert set(four['processes']) >= {'slaves_1-3', 'slaves_4-6'}  # 6 slaves, at most 4 each
    assert one['samples'] == four['samples'] == 101
    for key in ('final_positions', 'Vp_max', 'K_max', 'max_link_distance'):
        assert one[key] == four[key], key  # bit for bit
    assert one['missed_steps'] == four['missed_steps'] == 0


def test_default_closed_loop_keeps_links_follows_and_synchronises(tmp_path) -> None:
    m = run_experiment(tmp_path / 'run')
    scenario = load_scenario(DEFAULT_SCENARIO)
    assert m['connectivity_preserved'] and m['max_link_distance'] < scenario.radius
    assert all(not link['broken'] for link in m['links']) and len(m['links']) == 5
    assert m['centroid_displacement_along_f'] > 1.0  # the swarm followed the push along +x
    assert m['centroid_displacement'][0] > 1.0
    # after f = 0 (20 s): synchronised, and stopped to 2 % of the speed it followed at
    assert m['sync_error_final'] < 1e-3 and m['speed_final_max'] < 0.02 * m['follow_speed']
    # it followed at its design's follow speed (README "Following"), faster than 0d95bb9's
    # design (0.465 m/s)
    assert m['follow_speed'] == pytest.approx(m['design_follow_speed'], rel=0.05)
    assert m['follow_speed'] > 0.465
    assert m['Vp_max'] <= m['Vp_bound'] < m['psi_max']
    assert m['sim_time'] == 30.0 and m['missed_steps'] == 0
    for name in ('links', 'energy', 'gains', 'speeds', 'trajectories'):
        assert (tmp_path / 'run' / f'{name}.png').stat().st_size > 10_000
    assert np.isfinite(m['K_max'])


def test_realtime_mode_keeps_links_and_reports_latency(tmp_path) -> None:
    """Realtime runs a design validated for its measured timing (forces on time, some a
    period late: validation.realtime_timing): the swarm follows at least half as far as
    that loop predicts offline, and the world reports how late the forces were."""
    from swarm_teleop_core.controllers import swarm_controller
    from swarm_teleop_core.design import Design
    from swarm_teleop_core.metrics import displacement_along
    from swarm_teleop_core.simulate import simulate
    m = run_experiment(tmp_path / 'rt', '--no-plots', '--mode', 'realtime', duration=4.0)
    assert m['mode'] == 'realtime' and m['connectivity_preserved']
    design = Design.from_dict(json.loads((tmp_path / 'rt' / 'design.json').read_text()))
    # designed for the latency as covered (measured by an earlier run of this layout in this
    # test run's cache, else the constant), and the run says what it measured against it
    from swarm_teleop_core.validation import realtime_timing
    latency = m['latency']
    assert latency['source'] in ('measured', 'assumed')
    assert latency['covered_ms'] >= latency['design_p99_ms'] > 0
    expected = realtime_timing(0.02, latency['covered_ms'] / 1e3)[0]
    assert design.compute_delay_steps == expected == m['design_compute_delay_steps']
    assert design.covered_lateness_steps == expected + 1
    assert m['design_late_fraction_covered'] == 0.2
    assert latency['run_p99_ms'] == m['latency_p99_ms']
    assert latency['exceeded'] == (m['latency_p99_ms'] > latency['covered_ms'])
    assert m['worst_lateness_periods'] >= 0 and m['late_steps'] >= 0
    assert isinstance(m['held_ticks'], int) and m['held_ticks'] >= 0
    scenario = load_scenario(DEFAULT_SCENARIO)
    offline = simulate(scenario, swarm_controller('tree_connectivity', design, scenario.tree,
                                                  scenario.positions),
                       duration=m['sim_time'])
    predicted = displacement_along(offline.x, np.array([1.0, 0.0]))
    assert predicted > 0 and m['centroid_displacement_along_f'] > 0.5 * predicted
    assert 0 < m['latency_median_ms'] <= m['latency_p99_ms']
    # event-driven slaves answer a state when it comes, not on a timer of their own: the
    # typical answer is in well within the period (the world applies it at the next tick)
    assert m['latency_median_ms'] < 1000 * scenario.period
    # the world's own share: publishing the step's control topics, part of every latency
    assert 0 < m['publish_median_ms'] <= m['publish_p99_ms']
    assert m['publish_median_ms'] < m['latency_p99_ms']
    assert m['memory_total_mib'] > 0 and all(p['cpu_s'] > 0 for p in m['processes'].values())
    assert m['samples'] > 100  # about 200 steps of 20 ms; a loaded machine may record fewer


def test_on_baseline_push_the_law_keeps_a_wider_margin_than_matched_linear_consensus(
        tmp_path) -> None:
    """The same stiffness at x(0): the law's barrier holds the links at their initial length,
    linear consensus lets them stretch towards r (README, "Results")."""
    scenario = DEFAULT_SCENARIO.parent / 'baseline_push.yaml'
    margins = {}
    for controller in ('tree_connectivity', 'linear_consensus'):
        out = tmp_path / controller
        domain = fresh_domain_id()
        args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
                str(out), '--controller', controller, '--no-plots', '--duration', '20',
                '--domain-id', str(domain)]
        done = subprocess.run(args, capture_output=True, text=True, timeout=600,
                              env=ros_environment(domain, dict(os.environ)))
        assert done.returncode == 0, done.stderr[-3000:]
        m = json.loads((out / 'metrics.json').read_text())
        assert m['controller'] == controller and m['connectivity_preserved']
        assert m['missed_steps'] == 0
        margins[controller] = m['min_margin']
    assert margins['tree_connectivity'] > 0.25 > 0.1 > margins['linear_consensus'] > 0.0


def test_a_link_that_breaks_is_reported_lost_by_its_slaves(tmp_path) -> None:
    """A forced design that diverges when sampled at 20 ms (the naive pick of "Choosing the
    gains"): links reach r, range gating stops their relays, and the slaves report each
    neighbour lost, in their logs and controller states: held for hold_time while its last
    position is within r, at once (saying so) when that position is r or more away."""
    data = yaml.safe_load(DEFAULT_SCENARIO.read_text())
    data['control']['design'] = {'rho': 1, 'sigma': 0.1, 'eta': 1, 'gamma': 1, 'zeta': 1,
                                 'Gamma': 10, 'B': 10, 'q_fraction': 0.1}
    scenario = tmp_path / 'naive.yaml'
    scenario.write_text(yaml.safe_dump(data))
    out = tmp_path / 'naive'
    domain = fresh_domain_id()
    args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
            '--force', '--no-plots', '--duration', '3', '--domain-id', str(domain)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=600,
                          env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stderr[-3000:]
    m = json.loads((out / 'metrics.json').read_text())
    assert m['design']['forced'] and m['design']['period'] is None  # not validated at h
    assert not m['connectivity_preserved'] and m['missed_steps'] == 0
    lost = [r for r in m['neighbour_reports'] if r['status'] == 'lost']
    assert lost
    reporter, neighbour = lost[0]['reporter'], lost[0]['neighbour']
    # composed slaves share a log file; each line names its node
    log = '\n'.join(line for path in (out / 'logs').glob('slave*.log')
                    for line in path.read_text().splitlines() if f'[{reporter}]' in line)
    assert f'link to {neighbour} lost' in log
    held = f'no data from {neighbour}' in log
    out_of_range = f'link to {neighbour} lost (its last position' in log
    assert held or out_of_range, log
    if out_of_range:
        assert 'is r or more away' in log


def test_a_run_without_the_watchdog_starts_and_ends(tmp_path) -> None:
    """``--no-safety``: the start signal does not wait for the safety topics nobody
    publishes, and metrics.json says no watchdog reported."""
    m = run_experiment(tmp_path / 'bare', '--no-plots', '--no-safety', duration=1.0)
    assert m['samples'] == 51 and m['missed_steps'] == 0
    assert m['safety']['watchdog'] is False and m['safety']['events'] == []

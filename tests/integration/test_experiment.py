"""The experiment runner: MCAP contents, metrics from the bag, node death, Ctrl-C, refusal."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess

import pytest
from swarm_bringup.bag import read_messages, read_metadata
from swarm_bringup.processes import executable, ros_environment
from swarm_bringup.rundata import load_bag, metrics
from swarm_teleop_core import topics
from swarm_teleop_core.design import Design
from swarm_teleop_core.scenario import load_scenario
import yaml

from .harness import child_pid, DEFAULT_SCENARIO, default_scenario_data, fresh_domain_id, \
    start_runner, wait_for_progress, write_scenario


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('short')
    proc = start_runner(out, DEFAULT_SCENARIO, '--duration', '2.0')
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    return out, stdout


def test_metrics_recomputed_from_the_mcap_match(short_run) -> None:
    out, stdout = short_run
    recorded = json.loads((out / 'metrics.json').read_text())
    scenario = load_scenario(DEFAULT_SCENARIO)
    design = Design.from_dict(json.loads((out / 'design.json').read_text()))
    again = metrics(load_bag(out / 'run.mcap', scenario), design)
    for key in ('samples', 'final_positions', 'max_link_distance', 'sync_error_final',
                'centroid_displacement', 'Vp_max', 'connectivity_preserved', 'links',
                'neighbour_reports', 'control_rate_median_hz', 'real_time_factor'):
        assert again[key] == recorded[key], key
    assert recorded['samples'] == 101 and recorded['sim_time'] == 2.0
    assert 'every link kept' in stdout and f'results in {out}' in stdout


def test_metrics_carry_definitions_and_provenance(short_run) -> None:
    out, _ = short_run
    m = json.loads((out / 'metrics.json').read_text())
    figures = set(m) - {'definitions', 'provenance', 'controller', 'mode', 'complete',
                        'end_reason', 'scenario', 'design'}
    assert figures <= set(m['definitions']), figures - set(m['definitions'])
    provenance = m['provenance']
    assert provenance['commit'] is None or len(provenance['commit']) == 40
    assert provenance['packages']['numpy'] and provenance['date'].startswith('20')
    assert any('experiment' in part for part in provenance['command'])


def test_replot_rebuilds_every_figure_and_the_metrics_from_the_bag_alone(short_run,
                                                                         tmp_path) -> None:
    from PIL import Image
    out, _ = short_run
    recorded = json.loads((out / 'metrics.json').read_text())
    bag = tmp_path / 'shared.mcap'
    bag.write_bytes((out / 'run.mcap').read_bytes())  # nothing else of the run is at hand
    done = subprocess.run([str(executable('swarm_bringup', 'replot')), str(bag), '--out',
                           str(tmp_path / 'figs')], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    again = json.loads((tmp_path / 'figs' / 'metrics.json').read_text())
    for key in ('samples', 'final_positions', 'max_link_distance', 'links', 'Vp_max'):
        assert again[key] == recorded[key], key
    for name in ('links', 'energy', 'gains', 'effort', 'speeds', 'trajectories'):
        for fmt in ('png', 'svg', 'pdf'):
            assert (tmp_path / 'figs' / f'{name}.{fmt}').stat().st_size > 1000, (name, fmt)
    with Image.open(tmp_path / 'figs' / 'links.png') as image:
        assert image.size == (2400, 1350)  # 8 x 4.5 in at 300 dpi
    not_a_bag = tmp_path / 'notes.txt'
    not_a_bag.write_text('hello')
    bad = subprocess.run([str(executable('swarm_bringup', 'replot')), str(not_a_bag), '--out',
                          str(tmp_path / 'x')], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    assert 'notes.txt' in bad.stderr


def test_the_bag_holds_every_topic_with_ros2msg_schemas(short_run) -> None:
    out, _ = short_run
    from mcap.reader import make_reader
    with open(out / 'run.mcap', 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        header = reader.get_header()
    assert header.profile == 'ros2'
    channels = {c.topic: c for c in summary.channels.values()}  # absolute names, and
    channels.update({topics.relative('/', t): c for t, c in list(channels.items())})  # as given
    schemas = {s.id: s for s in summary.schemas.values()}
    for topic in (topics.CLOCK, topics.odom(1), topics.relay(1, 2), topics.cmd_force(3),
                  topics.controller_state(6), topics.OPERATOR_FORCE, topics.WORLD_LINKS,
                  topics.WORLD_MARKERS, '/rosout'):
        assert topic in channels, topic
        assert channels[topic].message_encoding == 'cdr'
        assert schemas[channels[topic].schema_id].encoding == 'ros2msg'
    odom_schema = schemas[channels[topics.odom(1)].schema_id]
    assert odom_schema.name == 'nav_msgs/msg/Odometry'
    assert b'MSG: geometry_msgs/PoseWithCovariance' in odom_schema.data
    # the monitoring topics in this project's interface types, with their definitions
    for topic, name in ((topics.WORLD_LINKS, 'TreeLinks'), (topics.WORLD_STATUS, 'WorldStatus'),
                        (topics.controller_state(6), 'ControllerState')):
        schema = schemas[channels[topic].schema_id]
        assert schema.name == f'swarm_teleop_interfaces/msg/{name}'
        assert b'MSG: std_msgs/Header' in schema.data
    diagnostics = schemas[channels[topics.DIAGNOSTICS].schema_id]
    assert diagnostics.name == 'diagnostic_msgs/msg/DiagnosticArray'
    counts = summary.statistics.channel_message_counts
    assert counts[channels[topics.odom(1)].id] >= 101
    assert counts[channels['/rosout'].id] > 0  # the nodes' log lines reach a viewer
    assert {chunk.compression for chunk in summary.chunk_indexes} == {'lz4'}
    meta = read_metadata(out / 'run.mcap')
    assert json.loads(meta['design']['json'])['feasible'] is True
    assert 'default_six_planar' in meta['scenario']['text']
    # the publishers' offered QoS, as rosbag2 records it: the latched start signal reads as
    # transient local (durability 1), the control loop as reliable (1) and volatile (2)
    start = yaml.safe_load(channels[topics.WORLD_START].metadata['offered_qos_profiles'])
    assert start and all(q['durability'] == 1 and q['reliability'] == 1 for q in start)
    clock = yaml.safe_load(channels[topics.CLOCK].metadata['offered_qos_profiles'])
    assert clock and all(q['durability'] == 2 and q['reliability'] == 1 for q in clock)


def test_the_bags_log_time_is_sim_time_and_its_publish_time_the_wall_clock(short_run) -> None:
    """Log time = the header's sim time (topics without one: the last /clock); publish time =
    the recorder's wall-clock arrival, which metrics and replot use."""
    out, _ = short_run
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from swarm_bringup.bag import message_class
    started = (out / 'design.json').stat().st_mtime_ns
    seen = set()
    with open(out / 'run.mcap', 'rb') as stream:
        for schema, channel, message in make_reader(stream).iter_messages(
                log_time_order=False):
            assert message.publish_time >= started - 60_000_000_000  # a wall clock
            msg = deserialize_message(message.data, message_class(schema.name))
            if channel.topic == '/clock':
                stamp = msg.clock
            elif hasattr(msg, 'header') and channel.topic != topics.ROSOUT:
                stamp = msg.header.stamp
            else:
                assert message.log_time < 1e12  # the last /clock: sim seconds, not wall time
                continue
            assert message.log_time == stamp.sec * 1_000_000_000 + stamp.nanosec, channel.topic
            seen.add(channel.topic)
    assert {topics.resolve('/', name) for name in (
        topics.CLOCK, topics.odom(1), topics.relay(1, 2), topics.cmd_force(3),
        topics.controller_state(6), topics.WORLD_LINKS, topics.WORLD_STATUS)} <= seen


def test_a_killed_slave_is_named_and_the_run_exits_nonzero(tmp_path) -> None:
    # one process per slave, so one slave can die alone
    proc = start_runner(tmp_path, DEFAULT_SCENARIO, '--duration', '30', '--slaves-per-process',
                        '1')
    try:
        wait_for_progress(tmp_path, 1.0, proc)
        victim = child_pid(proc.pid, 'slave_id:=3')
        os.kill(victim, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert 'node slave_3 died' in stderr and 'Traceback' not in stderr
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert m['complete'] is False
    assert m['events'][0]['event'] == 'node_died' and m['events'][0]['node'] == 'slave_3'
    assert sum(1 for _ in read_messages(tmp_path / 'run.mcap', {topics.odom(1)})) > 10


def test_ctrl_c_leaves_a_readable_bag_and_partial_metrics(tmp_path) -> None:
    proc = start_runner(tmp_path, DEFAULT_SCENARIO, '--duration', '30')
    try:
        wait_for_progress(tmp_path, 1.0, proc)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert 'Traceback' not in stderr
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert m['complete'] is False and m['end_reason'] == 'interrupted (Ctrl-C)'
    assert 0 < m['sim_time'] < 30
    n_odom = sum(1 for _ in read_messages(tmp_path / 'run.mcap', {topics.odom(2)}))
    assert n_odom >= m['samples'] > 0
    design = Design.from_dict(json.loads((tmp_path / 'design.json').read_text()))
    again = metrics(load_bag(tmp_path / 'run.mcap', load_scenario(DEFAULT_SCENARIO)), design)
    assert again['samples'] == m['samples'] and again['final_positions'] == m['final_positions']


def test_infeasible_scenario_is_refused_with_exit_2(tmp_path) -> None:
    data = default_scenario_data()
    data['control']['design'] = {'rho': 0.03, 'sigma': 1, 'eta': 0.3, 'gamma': 0.3,
                                 'zeta': 0.3, 'Gamma': 1000, 'B': 30, 'Q': 0.09, 'P': 0.001}
    proc = start_runner(tmp_path / 'out', write_scenario(tmp_path, data), '--force')
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert 'condition (23)' in stderr and 'Traceback' not in stderr
    assert not (tmp_path / 'out').exists()  # a refused run leaves no folder it created


def test_unvalidated_design_needs_force(tmp_path) -> None:
    data = default_scenario_data()  # the naive pick of the gain note: diverges at 20 ms
    data['control']['design'] = {'rho': 1, 'sigma': 0.1, 'eta': 1, 'gamma': 1, 'zeta': 1,
                                 'Gamma': 10, 'B': 10, 'q_fraction': 0.1}
    proc = start_runner(tmp_path / 'out', write_scenario(tmp_path, data))
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert 'refused (use --force' in stderr and 'does not keep every link' in stderr
    assert not (tmp_path / 'out').exists()


def test_rt_priority_runs_the_control_loop_under_sched_fifo_or_says_why_not(tmp_path):
    """Where SCHED_FIFO is permitted (root here) the world reports it and the run completes;
    elsewhere the runner refuses before starting anything, with the reason and exit 2."""
    permitted = shutil.which('chrt') is not None and subprocess.run(
        ['chrt', '--fifo', '10', 'true'], capture_output=True).returncode == 0
    domain = fresh_domain_id()
    done = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO), '--out',
         str(tmp_path), '--no-plots', '--mode', 'realtime', '--duration', '1.0',
         '--rt-priority', '10', '--domain-id', str(domain)],
        capture_output=True, text=True, timeout=300, env=ros_environment(domain, dict(os.environ)))
    if permitted:
        assert done.returncode == 0, done.stderr[-2000:]
        assert 'SCHED_FIFO 10' in (tmp_path / 'logs' / 'world_sim.log').read_text()
        m = json.loads((tmp_path / 'metrics.json').read_text())
        assert m['runtime']['rt_priority'] == 10 and m['connectivity_preserved']
    else:
        assert done.returncode == 2, done.stderr[-2000:]
        assert '--rt-priority' in done.stderr and 'Traceback' not in done.stderr
        assert not (tmp_path / 'run.mcap').exists()


def test_a_folder_with_another_run_is_refused_and_overwrite_replaces_that_run(tmp_path):
    old = tmp_path / 'old'
    (old / 'logs').mkdir(parents=True)
    for name in ('run.mcap', 'links.png', 'logs/world_sim.log', 'notes.txt'):
        (old / name).write_text('from an earlier run')
    (old / 'metrics.json').write_text(json.dumps({'complete': True, 'end_reason': 'finished'}))
    args = [str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO), '--out',
            str(old), '--no-plots', '--duration', '0.5', '--domain-id', str(fresh_domain_id())]
    refused = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and 'Traceback' not in refused.stderr
    assert f'--out {old}: holds another run (run.mcap, metrics.json, links.png)' in \
        refused.stderr and '--overwrite' in refused.stderr
    assert (old / 'run.mcap').read_text() == 'from an earlier run'  # nothing was touched
    done = subprocess.run(args + ['--overwrite'], capture_output=True, text=True, timeout=300,
                          env=ros_environment(fresh_domain_id(), dict(os.environ)))
    assert done.returncode == 0, done.stderr[-2000:]
    assert not (old / 'links.png').exists()  # the earlier run's figure is gone (--no-plots)
    assert json.loads((old / 'metrics.json').read_text())['sim_time'] == pytest.approx(0.5)
    assert (old / 'notes.txt').read_text() == 'from an earlier run'  # not a run's file: kept
    assert 'from an earlier run' not in (old / 'logs' / 'world_sim.log').read_text()


def test_a_folder_left_by_a_failed_run_takes_the_retry_without_overwrite(tmp_path):
    """What a run that failed after designing leaves (design, layout, scenario copy, logs,
    a partial bag, metrics saying it is incomplete): the retry replaces it, saying so."""
    failed = tmp_path / 'failed'
    (failed / 'logs').mkdir(parents=True)
    for name in ('run.mcap', 'design.json', 'foxglove_layout.json', 'scenario.yaml',
                 'logs/world_sim.log'):
        (failed / name).write_text('from the failed run')
    (failed / 'metrics.json').write_text(json.dumps(
        {'complete': False, 'end_reason': 'node slave_3 died (exit code 1)'}))
    domain = fresh_domain_id()
    done = subprocess.run([str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO),
                           '--out', str(failed), '--no-plots', '--duration', '0.5',
                           '--domain-id', str(domain)], capture_output=True, text=True,
                          timeout=300, env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stderr[-2000:]
    assert f'--out {failed}: replacing an incomplete run' in done.stdout
    assert json.loads((failed / 'metrics.json').read_text())['complete']
    assert 'from the failed run' not in (failed / 'logs' / 'world_sim.log').read_text()


def test_a_keyboard_session_without_a_terminal_is_refused_before_designing(tmp_path):
    """Checks that need no design come first (no 11 s of design for nothing), and the
    refused command leaves no folder behind."""
    out = tmp_path / 'results' / 'keys'
    done = subprocess.run([str(executable('swarm_bringup', 'experiment')), 'default.yaml',
                           '--out', str(out), '--drive', 'keyboard'], stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2 and 'Traceback' not in done.stderr
    assert '--drive keyboard needs a terminal on standard input' in done.stderr
    assert 'designing' not in done.stdout
    assert not (tmp_path / 'results').exists()

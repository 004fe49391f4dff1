"""Lossy and delayed relays injected by world_sim, and the closed loop running through them."""

from __future__ import annotations

import json
import os
import subprocess

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from swarm_bringup.processes import executable, ros_environment
from swarm_ros_common import stamp_ns
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import RelayDropped

from tests.integration.harness import DEFAULT_SCENARIO, fresh_domain_id, run_experiment


def test_drops_and_delays_are_applied_per_link(system) -> None:
    # no slaves: each step times out after step_timeout and is re-sent every step_timeout / 2;
    # at 0.02 s a probe lagging on a loaded machine fell more than the writers' 100-sample
    # history behind and lost relays (a reliable KEEP_LAST writer overwrites unacknowledged
    # samples): 0.1 s keeps the rate within what the probe reads
    system.start('world_sim', 'world_sim_node', 'world_sim',
                 scenario_file=str(DEFAULT_SCENARIO), clock_mode='lockstep', step_timeout=0.1,
                 startup_timeout=0.05, absent_after_missed=1, expect_operator=False,
                 physics='point_mass', link_faults='1-2:1.0:0;1-3:0.0:3;2-4:0.5:0')
    probe = system.probe
    odom = probe.subscribe(topics.odom(1), Odometry)
    lags = []
    dropped = probe.subscribe(topics.relay(1, 2), PoseStamped)
    delayed = probe.subscribe(
        topics.relay(1, 3), PoseStamped,
        lambda m: lags.append(stamp_ns(odom[-1].header.stamp) - stamp_ns(m.header.stamp)
                              if odom else None))
    lossy = probe.subscribe(topics.relay(4, 2), PoseStamped)
    clean = probe.subscribe(topics.relay(5, 2), PoseStamped)
    notices_to_1 = probe.subscribe(topics.relay_drops(1), RelayDropped)
    notices_to_4 = probe.subscribe(topics.relay_drops(4), RelayDropped)
    probe.spin_until(lambda: len(odom) > 0 and stamp_ns(odom[-1].header.stamp) >= 2_000_000_000,
                     60, '2 s of sim time', system.group)
    probe.spin_until(lambda: len(clean) >= 100, 60, 'the clean relays', system.group)
    # drop probability 1 on link 1-2: no position ever, a lockstep notice each step instead
    assert not dropped
    assert notices_to_1 and all((m.sender, m.receiver) == (2, 1) for m in notices_to_1)
    noticed = [stamp_ns(m.header.stamp) for m in notices_to_1]  # a re-sent step: again
    steps = sorted(set(noticed))
    assert noticed == sorted(noticed) and steps == list(range(steps[0], steps[-1] + 1,
                                                              20_000_000)), 'one per step'
    assert len(delayed) > 50 and not [m for m in delayed if m.header.frame_id != 'world']
    # a relay stamped t leaves with step t + 3h, after the state of t + 2h: it lags >= 2 steps
    late = [lag for lag in lags if lag is not None and lag >= 2 * 20_000_000]
    assert len(late) >= 0.9 * len(lags), lags[:20]
    assert all(m.header.frame_id == topics.WORLD_FRAME for m in lossy)
    from_2 = notices_to_4  # slave 4's only lossy link is with slave 2
    assert all(m.sender == 2 for m in from_2)

    # Slave 2's pose to slave 5 (clean), to slave 4 (lossy) and the notices of the lossy
    # ones dropped: each stream arrives in order, but they lag one another on a busy
    # machine, so they are compared by stamp up to where all three have arrived
    def stamps(messages) -> set[int]:
        return {stamp_ns(m.header.stamp) for m in messages}

    def common() -> range:  # the stamps all three streams cover (each may start later)
        streams = [stamps(clean), stamps(lossy), stamps(from_2)]
        return range(max(min(s) for s in streams), min(max(s) for s in streams) + 1)

    probe.spin_until(lambda: len([t for t in stamps(clean) if t in common()]) >= 100, 90,
                     'a hundred steps of all three streams', system.group)
    span = common()
    sent = {t for t in stamps(clean) if t in span}
    relayed = {t for t in stamps(lossy) if t in span}
    noticed = {t for t in stamps(from_2) if t in span}
    assert 0.3 * len(sent) < len(relayed) < 0.7 * len(sent)  # about half of link 2-4's
    # the others announced as dropped: a relay or a notice for every step, never both
    assert relayed | noticed == sent and not relayed & noticed


def test_closed_loop_through_lossy_links_completes_and_counts_drops(tmp_path) -> None:
    out = tmp_path / 'lossy'
    args = [str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO), '--out',
            str(out), '--no-plots', '--duration', '6', '--relay-drop', '0.3', '--relay-delay',
            '1', '--domain-id', str(fresh_domain_id())]
    done = subprocess.run(args, capture_output=True, text=True, timeout=600,
                          env=ros_environment(fresh_domain_id(), dict(os.environ)))
    assert done.returncode == 0, done.stderr[-3000:]
    m = json.loads((out / 'metrics.json').read_text())
    assert m['complete'] and m['sim_time'] == 6.0
    assert m['relays_dropped'] > 0.2 * 300 * 10  # 30 % of ~300 steps x 10 directed links
    assert m['connectivity_preserved']


def test_runs_with_dropped_relays_are_deterministic(tmp_path) -> None:
    """Dropped relays are announced in lockstep, so no slave waits on a timer for them."""
    first = run_experiment(tmp_path / 'a', '--no-plots', '--relay-drop', '0.3', duration=3.0)
    second = run_experiment(tmp_path / 'b', '--no-plots', '--relay-drop', '0.3', duration=3.0)
    clean = run_experiment(tmp_path / 'c', '--no-plots', duration=3.0)
    assert first['relays_dropped'] == second['relays_dropped'] > 0.2 * 150 * 10
    assert first['final_positions'] == second['final_positions'] != clean['final_positions']
    assert first['missed_steps'] == second['missed_steps'] == 0
    assert first['connectivity_preserved']


def test_a_delay_aware_design_keeps_a_14_slave_tree_with_relays_four_periods_late(
        tmp_path) -> None:
    """Through the real system (14 slave processes, lockstep): `--relay-delay 4` injects the
    delay and designs for it; every link is kept. (The delay-blind design loses links from 2
    periods: tests/unit/test_relay_delay.py, offline.)"""
    scenario = DEFAULT_SCENARIO.parent / 'random_tree_14.yaml'
    out = tmp_path / 'delay4'
    domain = fresh_domain_id()
    done = subprocess.run(
        [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
         '--no-plots', '--relay-delay', '4', '--duration', '6', '--domain-id', str(domain)],
        capture_output=True, text=True, timeout=900, env=ros_environment(domain, dict(os.environ)))
    assert done.returncode == 0, done.stderr[-3000:]
    m = json.loads((out / 'metrics.json').read_text())
    assert m['complete'] and m['sim_time'] == 6.0
    assert m['faults']['relay_delay_steps'] == 4 and m['design_relay_delay_steps'] == 4
    assert m['design']['validation']['relay_delay_steps'] == 4
    assert m['connectivity_preserved'] and m['min_margin'] > 0.0

"""Hostile or wrong input on the force topics, and a dying world: bounded, rejected, warned."""

from __future__ import annotations

import os
import signal
import time

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from swarm_teleop_core import topics

from tests.integration.harness import DEFAULT_SCENARIO, odom_state, TWO_SLAVES, wrench, \
    write_scenario


def _world(system, scenario, **params) -> None:
    settings = dict(scenario_file=str(scenario), clock_mode='lockstep', step_timeout=0.05,
                    startup_timeout=0.05, absent_after_missed=1, physics='point_mass')
    system.start('world_sim', 'world_sim_node', 'world_sim', **{**settings, **params})


def test_future_stamps_and_absurd_magnitudes_cannot_take_over_a_slave(system, tmp_path):
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    probe = system.probe
    legit = probe.publisher(topics.cmd_force(2), WrenchStamped)
    hostile = probe.publisher(topics.cmd_force(2), WrenchStamped)
    quiet = probe.publisher(topics.cmd_force(1), WrenchStamped)

    def act(msg: Odometry) -> None:
        t, x, v = odom_state(msg)
        # claims slave 2's id and a stamp 10 s ahead, with an absurd magnitude
        hostile.publish(wrench(t + 10_000_000_000, topics.slave_name(2), [1e9, 1e9]))
        legit.publish(wrench(t, topics.slave_name(2), [1e9, 0.0]))  # clipped to 3 N
        quiet.publish(wrench(t, topics.slave_name(1), [0.0, 0.0]))

    odom2 = probe.subscribe(topics.odom(2), Odometry, act)
    # Both slaves answer every step, and the world waits up to 5 s for each answer: a busy
    # machine does not make it step without the legitimate force (the claim below counts
    # every step's force exactly).
    _world(system, scenario, expect_operator=False, max_control_force=3.0, step_timeout=5.0,
           startup_timeout=5.0, absent_after_missed=5)
    probe.spin_until(lambda: odom2 and odom_state(odom2[-1])[0] >= 2_000_000_000, 120,
                     '2 s of sim time', system.group)
    steps = _distinct_steps(odom2)
    assert len(steps) >= 100
    # m_2 = 2 kg, |u| clipped to 3 N along x: every 20 ms step adds exactly 0.03 m/s along x;
    # the future-stamped force (which would add y, and would hold back the legitimate one as
    # older) is never applied
    for (t0, v0), (t1, v1) in zip(steps, steps[1:]):
        assert t1 - t0 == 20_000_000, f'a step is missing between t = {t0} and {t1} ns'
        if t0 >= 500_000_000:
            np.testing.assert_allclose(v1 - v0, [1.5 * 0.02, 0.0], rtol=1e-9, atol=1e-12,
                                       err_msg=f'the step from t = {t0} ns')
    log = system.group.tail('world_sim', 200)
    assert 'after the current step' in log and 'clipped to 3' in log
    assert 'stepping without it' not in log


def _distinct_steps(odometry: list[Odometry]) -> list[tuple[int, np.ndarray]]:
    """(t, v) of each step once, in order (a step the world re-sends arrives twice)."""
    seen: dict[int, np.ndarray] = {}
    for msg in odometry:
        t, _, v = odom_state(msg)
        seen.setdefault(t, v)
    return sorted(seen.items())


def test_a_second_operator_publisher_cannot_exceed_f_bar(system, tmp_path):
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    probe = system.probe
    first = probe.publisher(topics.OPERATOR_FORCE, WrenchStamped)
    second = probe.publisher(topics.OPERATOR_FORCE, WrenchStamped)

    def act(msg: Odometry) -> None:
        t = odom_state(msg)[0]
        first.publish(wrench(t, 'operator', [2.0, 0.0]))
        second.publish(wrench(t, 'intruder', [0.0, 100.0]))  # clipped to f_bar = 2 first

    odom1 = probe.subscribe(topics.odom(1), Odometry, act)
    _world(system, scenario, expect_operator=True)
    probe.spin_until(lambda: odom1 and odom_state(odom1[-1])[0] >= 2_000_000_000, 60,
                     '2 s of sim time', system.group)
    previous = None
    for msg in odom1:
        t, _, v = odom_state(msg)
        if previous is not None and t - previous[0] == 20_000_000:
            dv = v - previous[1]
            assert np.linalg.norm(dv) <= 2.0 * 0.02 * (1 + 1e-9)  # |f| <= f_bar, m_1 = 1
        previous = (t, v)
    probe.spin_until(lambda: 'has 2 publishers' in system.group.tail('world_sim', 200), 10,
                     'the world to warn about two operator publishers', system.group)


def test_slaves_stop_commanding_when_the_world_dies(system, tmp_path):
    for i in (1, 2, 3, 4, 5, 6):
        system.start(f'slave_{i}', 'swarm_slave_node', 'slave', slave_id=i,
                     scenario_file=str(DEFAULT_SCENARIO), use_sim_time=True)
    system.start('world_sim', 'world_sim_node', 'world_sim',
                 scenario_file=str(DEFAULT_SCENARIO), expect_operator=False)
    probe = system.probe
    forces = [probe.subscribe(topics.cmd_force(i), WrenchStamped) for i in range(1, 7)]
    probe.spin_until(lambda: all(len(f) > 20 for f in forces), 120,
                     'every slave to command for 20 steps', system.group)
    world = next(n for n in system.group.nodes if n.name == 'world_sim')
    os.kill(world.popen.pid, signal.SIGKILL)
    world.popen.wait(timeout=10)
    # What may still come: forces in flight, and the answer of a slave that holds its last
    # state without every relay (it answers after lockstep_wait, 1 s, with held positions,
    # by design). Wait until no force came for 3 s (a busy machine delays timers); commands
    # that go on never allow it.
    last = [time.monotonic(), -1]

    def drained() -> bool:
        total = sum(len(f) for f in forces)
        if total != last[1]:
            last[:] = [time.monotonic(), total]
        return time.monotonic() - last[0] > 3.0

    probe.spin_until(drained, 30, 'the last forces to come (none for 3 s)')
    counts = [len(f) for f in forces]
    later = time.monotonic() + 2.0
    probe.spin_until(lambda: time.monotonic() > later, 5, 'two quiet seconds')
    assert [len(f) for f in forces] == counts  # no stale commands once states stop


def test_runner_exits_nonzero_naming_a_dead_world_and_keeps_the_bag(tmp_path):
    from tests.integration.harness import child_pid, start_runner, wait_for_progress
    from swarm_bringup.bag import read_messages
    import json
    proc = start_runner(tmp_path, DEFAULT_SCENARIO, '--duration', '30')
    try:
        wait_for_progress(tmp_path, 1.0, proc)
        os.kill(child_pid(proc.pid, 'world_sim'), signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1 and 'node world_sim died' in stderr
    assert 'Traceback' not in stderr
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert m['complete'] is False and m['events'][0]['node'] == 'world_sim'
    recorded = sum(1 for _ in read_messages(tmp_path / 'run.mcap', {topics.odom(1)}))
    assert recorded >= m['samples'] > 0

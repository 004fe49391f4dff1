"""Realtime pose -> force latency of the system against the bare DDS round trip, in one run.

The system's latency is one DDS hop world -> slave, the slave's step, and one hop back: a
round trip. So it is compared with bare round trips (PoseStamped -> WrenchStamped) between
this process and an echo process that moves data as a slave does (raw CDR, EventsExecutor):

- ``back to back``: the next request goes out as soon as the answer is in, both processes
  stay hot (the usual DDS latency figure);
- ``one per period``: one request every h = 20 ms, as the control loop runs; both processes
  sleep between requests, as the world and the slaves do;
- the same under SCHED_FIFO 50 (``chrt``), when permitted.

Then the default scenario (6 slaves) in realtime through the experiment runner, by default
and with ``--rt-priority 50``; world_sim measures, for every state it publishes, the wall
time until each slave's force for that state arrives. Rounds alternate so that the machine's
drift hits every row alike.

Run: source install/setup.bash && .venv/bin/python bench/bench_latency.py [ROUNDS]
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import _common
from _common import alternated, experiment, markdown, save
import numpy as np

SAMPLES = 1000
WARM_UP = 50
PERIOD = 0.02
FIFO = ('chrt', '--fifo', '50')


def round_trips(period: float, samples: int) -> np.ndarray:
    """Round-trip times [ms] against an echo process; a request every ``period`` s (0: at
    once after the answer). Runs in this process, with the scheduling it was started with
    (the echo inherits it)."""
    import rclpy
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from swarm_bringup.processes import ros_environment
    from swarm_ros_common import CONTROL_QOS, make_executor, wire
    domain = int(os.environ['ROS_DOMAIN_ID'])
    echo = subprocess.Popen([sys.executable, str(Path(__file__).with_name('_echo_node.py'))],
                            env=ros_environment(domain))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('bench_ping', context=context)
    executor = make_executor('events', context)
    executor.add_node(node)
    answered: list[int] = []
    node.create_subscription(WrenchStamped, '/bench/pong',
                             lambda data: answered.append(wire.read_stamp(data)), CONTROL_QOS,
                             raw=True)
    pub = node.create_publisher(PoseStamped, '/bench/ping', CONTROL_QOS)
    request = wire.pose_template('bench')
    origin = np.zeros(3)
    try:
        # until the echo answers: matching is not symmetric at once (a reader the echo sees
        # may not see the echo's writer yet), so an early answer can be lost
        deadline = time.monotonic() + 60
        while not answered:
            if pub.get_subscription_count() > 0:
                pub.publish(request.fill(0, origin))
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise SystemExit('echo node did not answer within 60 s')
        times = []
        next_at = time.monotonic()
        for k in range(1, samples + WARM_UP + 1):
            if period > 0:
                next_at += period
                time.sleep(max(0.0, next_at - time.monotonic()))
            start = time.perf_counter_ns()
            pub.publish(request.fill(k, origin))
            give_up = time.monotonic() + 5.0
            while not answered or answered[-1] != k:
                executor.spin_once(timeout_sec=0.5)
                if time.monotonic() > give_up:
                    raise SystemExit(f'no answer to request {k} within 5 s')
            if k > WARM_UP:
                times.append((time.perf_counter_ns() - start) / 1e6)
        return np.array(times)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        echo.send_signal(signal.SIGINT)
        try:
            echo.wait(timeout=5)
        except subprocess.TimeoutExpired:
            echo.kill()


def round_trip_row(name: str, period: float, fifo: bool, domain: int) -> dict:
    """``round_trips`` in a child process (under SCHED_FIFO when ``fifo``)."""
    from swarm_bringup.processes import ros_environment
    command = [*(FIFO if fifo else ()), sys.executable, __file__, '--round-trips',
               str(period), str(SAMPLES)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600,
                          env=ros_environment(domain))
    if done.returncode != 0:
        return {'what': name, 'error': (done.stderr.strip().splitlines() or ['failed'])[-1]}
    times = np.array(json.loads(done.stdout.strip().splitlines()[-1]))
    return {'what': name, 'median_ms': float(np.median(times)),
            'p99_ms': float(np.percentile(times, 99)), 'samples': int(times.size)}


def system_row(name: str, extra: list[str]) -> dict:
    scenario = _common.ROOT / 'config' / 'scenarios' / 'default.yaml'
    with experiment(scenario, '--mode', 'realtime', '--duration', '10', *extra) as (m, _out):
        return {'what': name, 'median_ms': m['latency_median_ms'], 'p99_ms': m['latency_p99_ms'],
                'publish_median_ms': m['publish_median_ms'],
                'publish_p99_ms': m['publish_p99_ms'],
                'control_rate_hz': m['control_rate_median_hz'],
                'links_kept': m['connectivity_preserved']}


def fifo_permitted() -> bool:
    try:
        return subprocess.run([*FIFO, 'true'], capture_output=True).returncode == 0
    except FileNotFoundError:
        return False


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    domain = 1 + os.getpid() % 100
    fifo = fifo_permitted()
    plan = {
        'DDS round trip, back to back': lambda: round_trip_row(
            'DDS round trip, back to back', 0.0, False, domain),
        'DDS round trip, one per period (20 ms)': lambda: round_trip_row(
            'DDS round trip, one per period (20 ms)', PERIOD, False, domain),
        'system, 6 slaves, realtime': lambda: system_row('system, 6 slaves, realtime', []),
    }
    if fifo:
        plan['DDS round trip, one per period, SCHED_FIFO 50'] = lambda: round_trip_row(
            'DDS round trip, one per period, SCHED_FIFO 50', PERIOD, True, domain)
        plan['system, 6 slaves, realtime, --rt-priority 50'] = lambda: system_row(
            'system, 6 slaves, realtime, --rt-priority 50', ['--rt-priority', '50'])
    rows = alternated(rounds, list(plan), lambda name, k: {'round': k, **plan[name]()})
    table = []
    reference = [r['median_ms'] for r in rows if r['what'] == 'DDS round trip, back to back'
                 and 'median_ms' in r]
    for name in plan:
        mine = [r for r in rows if r['what'] == name and 'median_ms' in r]
        if not mine:
            table.append([name, 'failed', '', '', '', ''])
            continue
        medians = [r['median_ms'] for r in mine]
        p99 = [r['p99_ms'] for r in mine]
        world = (f'{np.median([r["publish_median_ms"] for r in mine]):.2f} / '
                 f'{np.median([r["publish_p99_ms"] for r in mine]):.2f}'
                 if 'publish_median_ms' in mine[0] else '')
        table.append([name, ', '.join(f'{x:.2f}' for x in medians),
                      ', '.join(f'{x:.2f}' for x in p99), f'{np.median(p99):.2f}', world,
                      f'{np.median(medians) / np.median(reference):.1f}' if reference else ''])
    text = markdown(['path', 'median [ms] (rounds)', 'p99 [ms] (rounds)', 'p99 median',
                     'of which the world publishing the step, median / p99 (medians) [ms]',
                     'median / back-to-back round trip'], table)
    text += ('\n\nRound trips: this process and an echo process, raw CDR and the EventsExecutor '
             f'as the slaves use, {SAMPLES} requests per round. System: the default scenario, '
             '10 s realtime, latency measured by world_sim from starting to publish a step to '
             'taking a slave\'s force for it (one round trip through a slave, after the '
             'world\'s own publishing of the states before it).'
             + ('' if fifo else ' SCHED_FIFO rows: not permitted on this machine.'))
    save('latency', rows, text,
         f'source install/setup.bash && .venv/bin/python bench/bench_latency.py {rounds}')


if __name__ == '__main__':
    if sys.argv[1:2] == ['--round-trips']:
        print(json.dumps(round_trips(float(sys.argv[2]), int(sys.argv[3])).tolist()))
    else:
        main()

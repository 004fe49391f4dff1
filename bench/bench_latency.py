"""Realtime mode: pose -> force latency of the running system against the bare DDS round trip.

Both measured in this one run: first 2,000 PoseStamped -> WrenchStamped round trips between
this process and an echo process (same QoS as the control loop), then the default scenario in
realtime mode through the experiment runner, whose world_sim measures, for every state it
publishes, the wall time until each slave's force for that state arrives.
Run: source install/setup.bash && .venv/bin/python bench/bench_latency.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import _common
from _common import markdown, save
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from swarm_bringup.processes import executable, ros_environment
from swarm_ros_common import CONTROL_QOS

SAMPLES = 2000


def dds_round_trip(domain: int) -> np.ndarray:
    env = ros_environment(domain)
    echo = subprocess.Popen([sys.executable, str(Path(__file__).with_name('_echo_node.py'))],
                            env=env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('bench_ping', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got: list[int] = []
    node.create_subscription(WrenchStamped, '/bench/pong',
                             lambda m: got.append(m.header.stamp.nanosec), CONTROL_QOS)
    pub = node.create_publisher(PoseStamped, '/bench/ping', CONTROL_QOS)
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() == 0 or node.count_publishers('/bench/pong') == 0:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise SystemExit('echo node did not come up')
        times = []
        for k in range(SAMPLES + 50):
            msg = PoseStamped()
            msg.header.stamp.nanosec = k
            start = time.perf_counter()
            pub.publish(msg)
            while not got or got[-1] != k:
                executor.spin_once(timeout_sec=1.0)
            if k >= 50:  # warm-up
                times.append(time.perf_counter() - start)
        return 1e3 * np.array(times)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        echo.send_signal(signal.SIGINT)
        try:
            echo.wait(timeout=5)
        except subprocess.TimeoutExpired:
            echo.kill()


def system_latency(domain: int) -> dict:
    scenario = _common.ROOT / 'config' / 'scenarios' / 'default.yaml'
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        done = subprocess.run(
            [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
             '--mode', 'realtime', '--duration', '15', '--no-plots', '--domain-id',
             str(domain)], capture_output=True, text=True, env=ros_environment(domain),
            timeout=600)
        if done.returncode != 0:
            raise SystemExit(done.stderr[-2000:])
        return json.loads((out / 'metrics.json').read_text())


def main() -> None:
    domain = 1 + os.getpid() % 100
    rtt = dds_round_trip(domain)
    metrics = system_latency(domain)
    rows = [{'what': 'bare DDS round trip (PoseStamped -> WrenchStamped, 2 processes)',
             'median_ms': float(np.median(rtt)), 'p99_ms': float(np.percentile(rtt, 99))},
            {'what': 'realtime system: state published -> slave force received (6 slaves)',
             'median_ms': metrics['latency_median_ms'], 'p99_ms': metrics['latency_p99_ms'],
             'links_kept': metrics['connectivity_preserved']}]
    for row in rows:
        row['median_ratio_to_dds'] = row['median_ms'] / rows[0]['median_ms']
    table = markdown(['path', 'median [ms]', 'p99 [ms]', 'median / DDS round trip'],
                     [(r['what'], r['median_ms'], r['p99_ms'], r['median_ratio_to_dds'])
                      for r in rows])
    table += ('\n\nThe system figure includes the wait for the slave\'s next timer tick '
              '(uniform in 0..h, h = 20 ms): realtime slaves sample on their own timers.')
    save('latency', rows, table,
         'source install/setup.bash && .venv/bin/python bench/bench_latency.py')


if __name__ == '__main__':
    main()

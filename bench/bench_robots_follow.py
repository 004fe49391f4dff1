"""Following on unicycles: the same driven session (``--drive twist``, 0.2 m/s along +x, i.e.
f = f_bar, for 8 s of run time) on ``--plant sim`` (the look-ahead points as the simulator's
point masses) and on ``--plant emulated`` (diff-drive robots, motion capture with noise,
20 ms latency, 2 % dropouts), alternated in one run; for the shipped scenario (f_bar = 1 N)
and for the same at f_bar = 0.5 N.

The follow speed is ``following.run_follow_speed`` on the run's record: of the look-ahead
points' states (``follow_speed`` in metrics.json) on both plants, and of the bodies by the
emulator's ground truth on the emulated one (``plant.ground_truth.follow_speed``).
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

from _common import main_or_tables, markdown, ROOT, save

NAME = 'robots_follow'
SCENARIO = ROOT / 'config' / 'scenarios' / 'unicycles.yaml'
SLOW = 0.5  # f_bar [N] of the second scenario: the shipped one pushed at half its f_bar
PUSH = 8.0  # s of run time


def _slow_scenario(directory: Path) -> Path:
    """The shipped scenario with f_bar = SLOW (its design's speeds nearer the limits')."""
    import yaml
    data = yaml.safe_load(SCENARIO.read_text())
    data['name'] = 'unicycles_four_slow'
    data['operator']['f_bar'] = SLOW
    for segment in data['operator']['profile']:
        segment['force'] = [min(SLOW, v) for v in segment['force']]
    path = directory / 'unicycles_slow.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _drive(plant: str, out: Path, domain: int, scenario: Path = SCENARIO) -> dict:
    import rclpy
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    exe = ROOT / 'install' / 'swarm_bringup' / 'lib' / 'swarm_bringup' / 'experiment'
    log = (out.parent / f'{plant}.log').open('w')
    proc = subprocess.Popen([str(exe), str(scenario), '--out', str(out), '--plant', plant,
                             '--drive', 'twist', '--no-plots', '--domain-id', str(domain)],
                            stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('bench_driver', context=context)
    forces = []
    node.create_subscription(WrenchStamped, 'operator/force',
                             lambda m: forces.append(m.header.stamp.sec +
                                                     m.header.stamp.nanosec * 1e-9), 10)
    pub = node.create_publisher(TwistStamped, 'cmd_vel', 10)
    push = TwistStamped()
    push.twist.linear.x = 0.2
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 400
    start = None
    last = 0.0
    while time.monotonic() < deadline and proc.poll() is None:
        executor.spin_once(timeout_sec=0.02)
        if forces and start is None:
            start = forces[-1]
        if start is not None and time.monotonic() - last > 0.05:
            pub.publish(push)
            last = time.monotonic()
        if start is not None and forces[-1] >= start + PUSH:
            break
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=300)
    log.close()
    metrics = json.loads((out / 'metrics.json').read_text())
    plant_ = metrics.get('plant', {})
    truth = plant_.get('ground_truth', {})
    return {'plant': plant, 'f_bar': SLOW if scenario != SCENARIO else 1.0,
            'follow_speed': metrics.get('follow_speed'),
            'design_follow_speed': metrics.get('design_follow_speed'),
            'body_follow_speed': truth.get('follow_speed'),
            'links_kept': metrics.get('connectivity_preserved'),
            'body_links_kept': truth.get('links_kept'),
            'body_min_margin': truth.get('min_margin'),
            'state_age_median_ms': plant_.get('state_age_median_ms'),
            'state_age_p99_ms': plant_.get('state_age_p99_ms'),
            'design_input_delay_steps': plant_.get('design_input_delay_steps', 0),
            'end_reason': metrics.get('end_reason')}


def tables(rows: list[dict]) -> str:
    return markdown(['plant', 'f_bar [N]', 'follow speed [m/s] (look-ahead states)',
                     'follow speed [m/s] (bodies, ground truth)', 'design follow speed',
                     'design input delay [periods]', 'links kept', 'body margin [m]',
                     'state age median / p99 [ms]'],
                    [[r['plant'], r.get('f_bar', 1.0), r['follow_speed'],
                      r['body_follow_speed'] or '-',
                      r['design_follow_speed'], r['design_input_delay_steps'],
                      r['links_kept'], r['body_min_margin'] if r['body_min_margin']
                      is not None else '-',
                      f"{r['state_age_median_ms']:.3g} / {r['state_age_p99_ms']:.3g}"
                      if r['state_age_median_ms'] is not None else '-'] for r in rows])


def main() -> int:
    rows = []
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    with tempfile.TemporaryDirectory() as tmp:
        slow = _slow_scenario(Path(tmp))
        for k in range(rounds):
            for scenario in (SCENARIO, slow):
                for plant in ('sim', 'emulated'):
                    rows.append(_drive(plant, Path(tmp) / f'{plant}_{scenario.stem}_{k}',
                                       int(os.environ.get('ROS_DOMAIN_ID', '71')), scenario))
                    print(json.dumps(rows[-1]), flush=True)
    save(NAME, rows, tables(rows), 'source install/setup.bash && .venv/bin/python '
         f'bench/bench_robots_follow.py {rounds}')
    return 0


if __name__ == '__main__':
    main_or_tables(NAME, tables, main)

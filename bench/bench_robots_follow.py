"""Following on unicycles: the same driven session (``--drive twist``, 0.2 m/s along +x, i.e.
f = f_bar, for 8 s of run time) on ``--plant sim`` (the look-ahead points as the simulator's
point masses) and on ``--plant emulated`` (diff-drive robots, motion capture with noise,
20 ms latency, 2 % dropouts), alternated in one run; for the shipped scenario (f_bar = 1 N)
and for the same at f_bar = 0.5 N and 0.3 N (at 0.3 N the design stays within the
TurtleBot3 limits: the look-ahead point may move at min(v_max, d w_max) = 0.142 m/s). A stop on a
late pose (a starved machine) is resumed by the driver and counted.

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
SLOWER = (0.5, 0.3)  # f_bar [N] of the other scenarios: the shipped one pushed softer (its
# design's speeds within the robots' limits at 0.3 N)
PUSH = 8.0  # s of run time


def _slow_scenario(directory: Path, f_bar: float) -> Path:
    """The shipped scenario with a smaller f_bar (its design's speeds nearer the limits')."""
    import yaml
    data = yaml.safe_load(SCENARIO.read_text())
    data['name'] = f'unicycles_four_f{f_bar:g}'
    data['operator']['f_bar'] = f_bar
    for segment in data['operator']['profile']:
        segment['force'] = [min(f_bar, v) for v in segment['force']]
    path = directory / f'unicycles_f{f_bar:g}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _drive(plant: str, out: Path, domain: int, scenario: Path = SCENARIO,
           f_bar: float = 1.0) -> dict:
    import rclpy
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from std_srvs.srv import Trigger
    from swarm_ros_common import LATCHED_QOS
    from swarm_teleop_interfaces.msg import SafetyStatus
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
    # a stop on a late pose (a starved machine) is resumed, as an operator would, and counted
    status: list = []
    node.create_subscription(SafetyStatus, 'safety/status', status.append, LATCHED_QOS)
    resume = node.create_client(Trigger, 'safety/resume')
    asked, stops = None, []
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
        if status and status[-1].stopped and status[-1].rule == 'pose_stale' and \
                (asked is None or asked.done()) and resume.service_is_ready():
            if not stops or stops[-1] != status[-1].trips:
                stops.append(status[-1].trips)
            asked = resume.call_async(Trigger.Request())
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=300)
    log.close()
    if not (out / 'metrics.json').exists():  # the run failed: say how, go on with the others
        tail = (out.parent / f'{plant}.log').read_text()[-1500:]
        print(f'{plant} {scenario.name}: no metrics.json; the run said:\n{tail}', flush=True)
        return {'plant': plant, 'f_bar': f_bar, 'late_pose_stops': len(stops),
                'follow_speed': None, 'design_follow_speed': None, 'body_follow_speed': None,
                'links_kept': None, 'body_links_kept': None, 'body_min_margin': None,
                'state_age_median_ms': None, 'state_age_p99_ms': None,
                'design_input_delay_steps': None, 'end_reason': 'failed'}
    metrics = json.loads((out / 'metrics.json').read_text())
    plant_ = metrics.get('plant', {})
    truth = plant_.get('ground_truth', {})
    return {'plant': plant, 'f_bar': f_bar, 'late_pose_stops': len(stops),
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
                     'state age median / p99 [ms]', 'late-pose stops resumed'],
                    [[r['plant'], r.get('f_bar', 1.0), r['follow_speed'],
                      r['body_follow_speed'] or '-',
                      r['design_follow_speed'], r['design_input_delay_steps'],
                      r['links_kept'], r['body_min_margin'] if r['body_min_margin']
                      is not None else '-',
                      f"{r['state_age_median_ms']:.3g} / {r['state_age_p99_ms']:.3g}"
                      if r['state_age_median_ms'] is not None else '-',
                      r.get('late_pose_stops', '-')] for r in rows])


def main() -> int:
    rows = []
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    with tempfile.TemporaryDirectory() as tmp:
        cases = [(SCENARIO, 1.0)] + [(_slow_scenario(Path(tmp), f), f) for f in SLOWER]
        for k in range(rounds):
            for scenario, f_bar in cases:
                for plant in ('sim', 'emulated'):
                    rows.append(_drive(plant, Path(tmp) / f'{plant}_{scenario.stem}_{k}',
                                       int(os.environ.get('ROS_DOMAIN_ID', '71')), scenario,
                                       f_bar))
                    print(json.dumps(rows[-1]), flush=True)
    save(NAME, rows, tables(rows), 'source install/setup.bash && .venv/bin/python '
         f'bench/bench_robots_follow.py {rounds}')
    return 0


if __name__ == '__main__':
    main_or_tables(NAME, tables, main)

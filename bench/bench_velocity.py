"""Velocity tracking: does a Twist command of v m/s move the swarm at v m/s?

The issue's measurement, as a benchmark: ``experiment default.yaml --drive twist`` (realtime,
open-ended, the design for the realtime loop), a Twist of ``linear.x = v`` published at 20 Hz
on /cmd_vel from before the start, the session ended with SIGINT once /clock passes
``END`` s; from the bag alone, the centroid's mean velocity along x over sim time
[``FROM``, ``END``] s (the swarm has contracted from its initial spread and reached its speed
by then), the largest |f| and whether every link was kept. For each build (``BEFORE``, by
default the commit this change started from, f = 5 N per m/s x v; and today's ``install/``,
velocity tracking), in alternation, at v = 0.3 and 0.6 m/s.

Run: source install/setup.bash && .venv/bin/python bench/bench_velocity.py [ROUNDS]
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

from _common import alternated, main_or_tables, markdown, ROOT, save

BEFORE = os.environ.get('BEFORE', '51d092c')
SCENARIO = ROOT / 'config' / 'scenarios' / 'default.yaml'
SPEEDS = (0.3, 0.6)
FROM, END = 8.0, 14.0  # sim s


def build(commit: str) -> Path:
    """The commit's install/, built once in a worktree of its own (make setup, sharing this
    checkout's virtual environment)."""
    base = Path(tempfile.gettempdir()) / f'swarm_velocity_{commit}'
    install = base / 'install'
    if (install / '.built').exists():
        return install
    if not base.exists():
        subprocess.run(['git', 'worktree', 'add', '--detach', str(base), commit], cwd=ROOT,
                       check=True, capture_output=True)
        (base / '.venv').symlink_to(ROOT / '.venv')
    subprocess.run(['make', 'setup'], cwd=base, check=True, capture_output=True)
    return install


def one_session(install: Path, speed: float, domain: int) -> dict:
    """One driven session at ``speed``; the figures from its bag."""
    import numpy as np
    import rclpy
    import rclpy.executors
    from geometry_msgs.msg import Twist
    from swarm_bringup.processes import ros_environment
    from swarm_bringup.rundata import load_recorded_run
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node('bench_velocity', context=context)
        command = node.create_publisher(Twist, '/cmd_vel', 10)
        msg = Twist()
        msg.linear.x = speed
        node.create_timer(0.05, lambda: command.publish(msg))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spinning = threading.Thread(target=executor.spin, daemon=True)
        spinning.start()
        # the domain must hold no other swarm (another checkout's tests pick domains by
        # offsets): wait until nobody publishes slave 1's odometry, and watch it during the run
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < 3.0:
            if node.count_publishers('/slave_1/odom'):
                quiet_since = time.monotonic()
            time.sleep(0.2)
        shared = [0]
        runner = (f'source {install}/setup.bash && exec {install}/swarm_bringup/lib/'
                  f'swarm_bringup/experiment {SCENARIO} --out {out} --no-plots --drive twist '
                  f'--domain-id {domain}')
        proc = subprocess.Popen(['bash', '-c', runner], stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=ros_environment(domain), start_new_session=True)
        # sim time from the runner's own status line (a /clock of this domain could be
        # another run's: the tests of other checkouts pick domains by offsets)
        sim, lines = [0.0], []

        def read() -> None:
            for line in proc.stdout:
                lines.append(line)
                found = re.match(r't =\s+([0-9.]+) /', line)
                if found:
                    sim[0] = float(found.group(1))
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        deadline = time.monotonic() + 900
        while sim[0] < END + 0.2 and proc.poll() is None and time.monotonic() < deadline:
            shared[0] = max(shared[0], node.count_publishers('/slave_1/odom'))
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=300)
        reader.join(timeout=30)
        log = ''.join(lines)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        if proc.returncode != 0:
            raise SystemExit(f'{install}: session failed:\n{log[-2000:]}')
        if shared[0] > 1:
            return {}  # another swarm in the domain: run it again
        scenario, _design, data = load_recorded_run(out / 'run.mcap')
        series = data.series()
        t, centroid = series['t'], series['x'].mean(axis=1)
        first, last = np.searchsorted(t, FROM), np.searchsorted(t, END) - 1
        velocity = (centroid[last] - centroid[first]) / (t[last] - t[first])
        f = np.linalg.norm(series['f'], axis=1)
        kept = bool(np.all(np.linalg.norm(
            series['x'][:, scenario.tree.edge_array[:, 0]] -
            series['x'][:, scenario.tree.edge_array[:, 1]], axis=-1) < scenario.radius))
        return {'commanded_m_s': speed, 'centroid_m_s': float(velocity[0]),
                'ratio': float(velocity[0] / speed), 'f_max_N': float(f.max()),
                'f_bar_N': scenario.f_bar, 'links_kept': kept}


def tables(rows: list[dict]) -> str:
    return markdown(['build', 'commanded [m/s]', 'centroid [m/s]', 'ratio', 'max \\|f\\| [N]',
                     'links kept'],
                    [[r['build'], r['commanded_m_s'], r['centroid_m_s'], r['ratio'],
                      r['f_max_N'], r['links_kept']] for r in rows])


def main() -> int:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    builds = {f'before ({BEFORE}, f = 5 N per m/s x v)': build(BEFORE),
              'now (velocity tracking)': ROOT / 'install'}
    names = [f'{b}|{v}' for b in builds for v in SPEEDS]
    domain = int(os.environ.get('ROS_DOMAIN_ID', '74'))  # one session at a time

    def run_one(name: str, _round: int) -> dict:
        label, speed = name.split('|')
        for _attempt in range(5):
            row = one_session(builds[label], float(speed), domain)
            if row:
                return {'build': label, **row}
            print(f'{name}: another swarm shared the domain; again', flush=True)
        raise SystemExit(f'{name}: the domain {domain} was never free of another swarm')
    rows = alternated(rounds, names, run_one)
    save('velocity', rows, tables(rows), 'source install/setup.bash && .venv/bin/python '
         f'bench/bench_velocity.py {rounds}  (machine loaded by other engineers)')
    return 0


if __name__ == '__main__':
    main_or_tables('velocity', tables, main)

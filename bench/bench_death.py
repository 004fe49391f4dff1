"""A slave dying in a realtime session: what it costs the others, before and after.

The issue's measurement, as a benchmark: a realtime run of the 8-slave tree
(``config/scenarios/eight_hosts.yaml``, on one host) with ``--tolerate-slave-death``, one
slave process per slave, the slave 8 process killed (SIGKILL) once the runner reports
t >= 3.9 s; 20 s of sim time. For each build (``BEFORE``, default 0d95bb9, built in a
worktree of its own, and today's ``install/``), in alternation: the wall time of the run, the
lowest real-time factor, how many times the world slowed down, and the links kept.

Run (idle machine): source install/setup.bash && .venv/bin/python bench/bench_death.py [ROUNDS]
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import time

from _common import alternated, main_or_tables, markdown, ROOT, save
from bench_runtime import build_commit, descendants

BEFORE = os.environ.get('BEFORE', '0d95bb9')
SCENARIO = ROOT / 'config' / 'scenarios' / 'eight_hosts.yaml'
KILL_AT = 3.9  # sim s
VICTIM = 8


def one_run(install: Path, domain: int) -> dict:
    from swarm_bringup.processes import ros_environment
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        command = (f'source {install}/setup.bash && exec {install}/swarm_bringup/lib/'
                   f'swarm_bringup/experiment {SCENARIO} --out {out} --no-plots --mode realtime '
                   f'--duration 20 --tolerate-slave-death --slaves-per-process 1 '
                   f'--domain-id {domain} --timeout 1200')
        started = time.monotonic()
        proc = subprocess.Popen(['bash', '-c', command], env=ros_environment(domain),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        killed_at_wall = None
        for line in proc.stdout:
            match = re.match(r'^t = +([0-9.]+) /', line)
            if match and float(match.group(1)) >= KILL_AT and killed_at_wall is None:
                victim = [pid for pid, cmd in descendants(proc.pid).items()
                          if f'slave_id:={VICTIM}' in cmd and 'bash' not in cmd]
                os.kill(victim[0], signal.SIGKILL)
                killed_at_wall = time.monotonic() - started
        proc.wait()
        wall = time.monotonic() - started
        if proc.returncode != 0:
            raise SystemExit(f'run failed:\n{proc.stderr.read()[-2000:]}')
        m = json.loads((out / 'metrics.json').read_text())
    changes = m.get('real_time_factor_changes') or []
    kept = [link for link in m['links'] if VICTIM not in (link['i'], link['j'])]
    return {'wall_s': wall, 'killed_at_wall_s': killed_at_wall,
            'sim_s': m['sim_time'], 'lowest_factor': min([c['to'] for c in changes] + [1.0]),
            'slowdowns': sum(c['action'] == 'slow' for c in changes),
            'other_links_kept': all(not link['broken'] for link in kept),
            'real_time_factor': m.get('real_time_factor')}


def tables(rows: list[dict]) -> str:
    return markdown(['build', 'round', 'wall time of the 20 s run [s]', 'lowest real-time '
                     'factor', 'slow-downs', 'other links kept', 'killed at wall [s]'],
                    [[r['build'], r['round'], r['wall_s'], r['lowest_factor'], r['slowdowns'],
                      r['other_links_kept'], r['killed_at_wall_s']] for r in rows])


def main() -> int:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    builds = {BEFORE: build_commit(BEFORE), 'today': ROOT / 'install'}

    def run_one(name: str, k: int) -> dict:
        domain = 1 + (os.getpid() + 11 * k + len(name)) % 100
        return {'build': name, 'round': k, **one_run(builds[name], domain)}
    rows = alternated(rounds, list(builds), run_one)
    save('death', rows, tables(rows), 'source install/setup.bash && .venv/bin/python '
         f'bench/bench_death.py {rounds}')
    return 0


if __name__ == '__main__':
    main_or_tables('death', tables, main)

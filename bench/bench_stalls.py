"""Stalls of the lockstep runtime: Fast DDS's default writer heartbeat (3 s) against the
system's profile (config/dds/fastdds_profiles.xml, 250 ms), alternated on one scenario.

A sample lost on the way (a full shared-memory port of 512 messages, e.g. the recorder's,
which takes about 240 messages a step at N = 48) is repaired only at the next heartbeat; a
lockstep world waits for it. Per run: the steady real-time factor (from step 5 to the end,
by the recorder's arrival times of /world/status), the longest gap between two steps, and
the recorded sample count.

Run (idle machine): source install/setup.bash && .venv/bin/python bench/bench_stalls.py [N R]
"""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys
import tempfile

from _common import alternated, markdown, ROOT, save, write_random_scenario
import numpy as np
from swarm_bringup.bag import read_messages
from swarm_bringup.processes import DDS_PROFILES_VARIABLE, dds_profiles, ros_environment
from swarm_ros_common import codec
from swarm_teleop_core import topics

CONFIGS = ('Fast DDS default (3 s)', 'profile (250 ms)')


def run(scenario: Path, profile: bool, domain: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = ros_environment(domain)
        env.pop(DDS_PROFILES_VARIABLE, None)
        if profile:
            env[DDS_PROFILES_VARIABLE] = dds_profiles()
        done = subprocess.run(
            [str(ROOT / 'install/swarm_bringup/lib/swarm_bringup/experiment'), str(scenario),
             '--out', f'{tmp}/out', '--no-plots', '--domain-id', str(domain)],
            env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f'run failed:\n{done.stderr[-2000:]}')
        steps = np.array([(codec.decode_world_status(msg)['step'], wall / 1e9)
                          for topic, _type, wall, msg in read_messages(Path(tmp) / 'out/run.mcap')
                          if topic == topics.resolve(topics.ROOT, topics.WORLD_STATUS)])
        m = json.loads((Path(tmp) / 'out/metrics.json').read_text())
    first = int(np.searchsorted(steps[:, 0], 5))
    k, wall = steps[first:, 0], steps[first:, 1]
    return {'steady_real_time_factor': float((k[-1] - k[0]) * 0.02 / (wall[-1] - wall[0])),
            'longest_gap_s': float(np.diff(wall).max()), 'samples': m['samples'],
            'links_kept': m['connectivity_preserved']}


def main() -> None:
    n, rounds = (int(sys.argv[1]), int(sys.argv[2])) if len(sys.argv) > 2 else (48, 4)
    with tempfile.TemporaryDirectory() as tmp:
        scenario = write_random_scenario(tmp, n, n, duration=4.0, push_time=2.0)
        rows = alternated(rounds, CONFIGS, lambda name, k: {
            'N': n, 'config': name, 'round': k,
            **run(scenario, name == CONFIGS[1], 81)})
    table = []
    for name in CONFIGS:
        mine = [r for r in rows if r['config'] == name]
        f = [r['steady_real_time_factor'] for r in mine]
        g = [r['longest_gap_s'] for r in mine]
        table.append([name, ', '.join(f'{x:.2f}' for x in f), f'{np.median(f):.2f}',
                      ', '.join(f'{x:.2f}' for x in g), f'{max(g):.2f}',
                      ', '.join(str(r['samples']) for r in mine)])
    save('stalls', rows, f'N = {n}, lockstep, h = 20 ms, 4 s, {rounds} alternated rounds\n\n'
         + markdown(['writer heartbeat', 'steady real-time factors', 'median',
                     'longest gap between steps [s]', 'worst', 'samples'], table),
         f'source install/setup.bash && .venv/bin/python bench/bench_stalls.py {n} {rounds}')


if __name__ == '__main__':
    main()

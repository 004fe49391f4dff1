"""Where a lockstep step's CPU goes, per role and per layer (real processes, py-spy --native).

For N = 6 and 48 (random planar trees, h = 20 ms, default configuration) the runner runs the
real system in lockstep. While it is in steady state, py-spy samples every process (the
world, each slave group, the master bridge, the runner with its recorder) with native stacks,
and /proc gives each one's CPU time over the same window. Each sample is put in one layer,
from the innermost frame out:

- ``DDS write``: under ``Publisher.publish`` (rcl -> rmw -> Fast DDS, shared-memory push);
- ``DDS take``: under ``rcl_take*`` (the executor taking a message from Fast DDS);
- ``executor``: other native code under ``spin_once`` (rclpy's EventsExecutor and pybind11);
- ``message conversion``: rclpy converting a message to or from Python;
- ``MCAP``: the mcap package writing the bag;
- ``MuJoCo``: the physics step;
- ``numpy``: numpy calls, from wherever they are made;
- ``rclpy Python``: rclpy's own Python (``Context.ok``, the publisher wrapper, time source);
- ``project Python``: this project's Python (law, neighbour tracker, CDR templates, world,
  recorder, runner), numpy excluded.

Samples of a thread asleep (innermost frame a wait) are left out: py-spy's native mode
reports them too.

A layer's share of a process's samples times that process's CPU per step gives CPU ms per
step. The sum of the first three layers over all processes is a floor: the CPU that rclpy and
Fast DDS need for this many messages per step, which no change to the Python can remove.
py-spy pauses a process to sample it, which slows the run a little; shares are what matter,
and they are estimates: the MCAP share was found overstated by an A/B of the lever (README,
"Where the time goes").

Run (idle machine, root or ptrace rights): source install/setup.bash &&
.venv/bin/python bench/bench_profile.py
"""

from __future__ import annotations

from collections import Counter
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from _common import main_or_tables, markdown, ROOT, save, write_random_scenario
from bench_runtime import descendants
import numpy as np
from swarm_bringup.bag import read_messages
from swarm_bringup.processes import process_usage, ros_environment
from swarm_ros_common import codec
from swarm_teleop_core import topics

SIZES = (6, 48)
SIM_DURATION = {6: 120.0, 48: 30.0}  # long enough for the window, ended by SIGINT
WARM_UP = 4.0  # wall seconds after the first step before sampling
WINDOW = 12  # wall seconds sampled
RATE = 25  # py-spy samples per second
ROLES = ('world', 'slave groups', 'master bridge', 'runner+recorder')
MIDDLEWARE = ('DDS write', 'DDS take', 'executor')
LAYERS = ('DDS write', 'DDS take', 'executor', 'message conversion', 'MCAP', 'MuJoCo',
          'numpy', 'rclpy Python', 'project Python', 'other')
# innermost frame first: the first rule that matches a frame names the sample's layer; a
# rule is (layer, patterns in native frames, patterns in Python frames)
RULES = (
    ('message conversion', ('convert_to_py', 'convert_from_py'),
     ('deserialize_message', 'serialize_message')),
    ('DDS take', ('rcl_take',), ()),
    ('DDS write', (), ('Publisher.publish',)),
    ('MuJoCo', ('libmujoco',), ('mujoco/',)),
    ('MCAP', (), ('mcap/',)),
    ('numpy', ('_multiarray_umath', 'numpy/'), ('numpy/',)),
    ('executor', (), ('run_nodes', 'drain (', 'spin_once')),
    ('rclpy Python', (), ('rclpy/', 'builtin_interfaces/', 'rosgraph_msgs/')),
    ('project Python', (), ('swarm_teleop_core/', 'swarm_ros_common/', 'world_sim_node/',
                            'swarm_slave_node/', 'swarm_bringup/', 'master_bridge_node/')),
)


# a sample whose innermost frame is one of these is a thread asleep, not CPU
WAITS = ('pthread_cond_wait', 'pthread_cond_timedwait', 'sem_wait', 'sem_timedwait',
         'epoll_wait', 'poll (', 'select (', 'nanosleep', 'futex_wait', 'recvmsg', 'recvfrom')


def layer_of(frames: list[str]) -> str:
    """The layer of one sample, its frames listed outermost first (py-spy: Python frames
    read ``function (file.py:line)``, native ones ``symbol (library)``)."""
    named = next((f for f in reversed(frames) if not f.startswith('0x')), '')
    if any(w in named for w in WAITS):  # (under it, libc's anonymous futex call)
        return 'waiting'
    for frame in reversed(frames):
        python = '.py:' in frame
        for layer, native_patterns, python_patterns in RULES:
            if any(p in frame for p in (python_patterns if python else native_patterns)):
                return layer
    return 'other'


def layers(raw: Path) -> Counter:
    """Samples per layer of a py-spy ``--format raw`` file."""
    counts: Counter = Counter()
    for line in raw.read_text().splitlines():
        stack, _, n = line.rpartition(' ')
        if stack:
            counts[layer_of(stack.split(';'))] += int(n)
    return counts


def find_processes(root: int) -> dict[str, tuple[str, int]]:
    """name -> (role, pid) of every node process of one run and of the runner (``root``)."""
    found = {'runner': ('runner+recorder', root)}
    for pid, cmd in sorted(descendants(root).items()):
        for role, marker in (('world', 'world_sim_node/world_sim'),
                             ('slave groups', 'slave_group'),
                             ('master bridge', 'master_bridge_node/master_bridge')):
            if marker in cmd and '/python' in cmd.split()[0]:
                found[f'{role} {pid}'] = (role, pid)
    return found


def profile(n: int, scenario: Path, spy: str) -> list[dict]:
    """One run of N slaves: a row per role (CPU ms per step, share of each layer)."""
    domain = 1 + (os.getpid() + n) % 100
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        runner = subprocess.Popen(
            [str(ROOT / 'install/swarm_bringup/lib/swarm_bringup/experiment'), str(scenario),
             '--out', str(out), '--no-plots', '--domain-id', str(domain)],
            env=ros_environment(domain), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            text=True, start_new_session=True)
        for line in runner.stdout:  # the first progress line: the world is stepping
            if line.startswith('t = '):
                break
        time.sleep(WARM_UP)
        procs = find_processes(runner.pid)
        before = {name: process_usage(pid)['cpu_s'] for name, (_, pid) in procs.items()}
        t0 = time.time()
        spies = {name: subprocess.Popen(
            [spy, 'record', '-p', str(pid), '-d', str(WINDOW), '-r', str(RATE), '--native',
             '-f', 'raw', '-o', str(Path(tmp) / f'{pid}.txt')],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            for name, (_, pid) in procs.items()}
        for name, proc in spies.items():
            if proc.wait() != 0:
                os.killpg(runner.pid, signal.SIGKILL)
                raise SystemExit(f'py-spy on {name} failed: {proc.stderr.read()[-500:]}')
        t1 = time.time()
        cpu = {name: process_usage(pid)['cpu_s'] - before[name]
               for name, (_, pid) in procs.items()}
        samples = {name: layers(Path(tmp) / f'{pid}.txt') for name, (_, pid) in procs.items()}
        runner.send_signal(signal.SIGINT)
        runner.communicate(timeout=120)
        steps = [(wall / 1e9, codec.decode_world_status(msg)['step'])
                 for topic, _type, wall, msg in read_messages(out / 'run.mcap')
                 if topic == topics.resolve(topics.ROOT, topics.WORLD_STATUS)]
    walls, numbers = np.array(steps).T
    stepped = np.interp(t1, walls, numbers) - np.interp(t0, walls, numbers)
    rows = []
    for role in ROLES:
        mine = [name for name, (r, _) in procs.items() if r == role]
        ms = {k: 0.0 for k in LAYERS}
        for name in mine:  # each process's CPU split by its own samples' layers
            busy = sum(v for k, v in samples[name].items() if k != 'waiting') or 1
            for k in LAYERS:
                ms[k] += 1e3 * cpu[name] / stepped * samples[name][k] / busy
        rows.append({'N': n, 'role': role, 'processes': len(mine),
                     'cpu_ms_per_step': sum(ms.values()), 'layer_ms_per_step': ms,
                     'steps_per_s': stepped / (t1 - t0)})
        print(rows[-1], flush=True)
    return rows


def table(rows: list[dict]) -> str:
    """Per N: CPU ms per step by role and layer, and the floor the middleware alone sets."""
    lines = []
    cores = os.cpu_count() or 1
    for n in SIZES:
        mine = [r for r in rows if r['N'] == n]
        rate = mine[0]['steps_per_s']
        total = {k: sum(r['layer_ms_per_step'][k] for r in mine) for k in LAYERS}
        lines.append(f'N = {n}: {rate:.1f} steps/s while sampled (real-time factor '
                     f'{rate * 0.02:.2f}). CPU ms per step, by layer (share of the role):\n')
        table_rows = [(f"{r['role']} ({r['processes']})", r['cpu_ms_per_step'],
                       *(f"{r['layer_ms_per_step'][k]:.2f} "
                         f"({100 * r['layer_ms_per_step'][k] / r['cpu_ms_per_step']:.0f}%)"
                         for k in LAYERS)) for r in mine]
        table_rows.append(('all', sum(total.values()), *(f'{total[k]:.2f}' for k in LAYERS)))
        lines.append(markdown(['role (processes)', 'CPU ms/step', *LAYERS], table_rows))
        floor = sum(total[k] for k in MIDDLEWARE)
        lines.append(f'\nrclpy and Fast DDS alone ({", ".join(MIDDLEWARE)}): {floor:.2f} ms '
                     f'of CPU per step. On {cores} cores a step cannot take less than '
                     f'{floor / cores:.2f} ms even if every line of Python cost nothing: a '
                     f'real-time factor of at most {20.0 / (floor / cores):.2f} at h = 20 ms.\n')
    return '\n'.join(lines)


def main() -> int:
    spy = shutil.which('py-spy', path=str(ROOT / '.venv' / 'bin')) or shutil.which('py-spy')
    if spy is None:
        print('bench_profile: py-spy not found (make setup installs it)', file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in SIZES:
            scenario = write_random_scenario(tmp, n, n, duration=SIM_DURATION[n], push_time=2.0)
            rows += profile(n, scenario, spy)
    save('profile', rows, table(rows),
         'source install/setup.bash && .venv/bin/python bench/bench_profile.py')
    return 0


if __name__ == '__main__':
    main_or_tables('profile', table, main)

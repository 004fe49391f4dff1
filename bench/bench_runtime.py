"""The runtime at swarm scale: each lever against the runtime before it, side by side.

For N = 6, 12, 24, 48 (random planar trees, h = 20 ms) the experiment runner runs the real
system in lockstep and in realtime, under these configurations:

- ``before``: the runtime before this work (git commit ``BASELINE``: one process per slave,
  SingleThreadedExecutor, messages converted by rclpy, timer-driven realtime slaves), built
  into a worktree of its own;
- ``wire, 1/proc, single``: today's nodes (CDR templates and raw reads on the control loop,
  event-driven realtime slaves), still one process per slave and the SingleThreadedExecutor;
- ``wire, 1/proc, events``: the same with the EventsExecutor;
- ``default``: slaves composed, one slave_group process per core, EventsExecutor;
- ``default, monitor 5``: the same with monitoring topics every 5 steps;
- ``default, monitoring unstamped`` (N = 6 and 48 lockstep, N = 24 realtime): the default of
  commit ``PREVIOUS`` (its own worktree), whose ``/world/links`` and ``controller_state`` were
  headerless Float64MultiArray messages converted by rclpy; today they are stamped
  CDR templates patched in place (swarm_teleop_interfaces messages since the interface package).

Every process's CPU time and peak memory are sampled from /proc while it runs; the CPU per
control step of each role (world, slaves, master bridge, runner with its recorder) is the
slope between the 5th and the last step (start-up excluded), the steps' wall times coming
from the world's status messages in the bag.

Run (idle machine): source install/setup.bash && .venv/bin/python bench/bench_runtime.py
A/B against a commit: ... bench_runtime.py --ab N ROUNDS [COMMIT [MODE [RUNNER OPTIONS...]]]
Configurations of CONFIGS: ... bench_runtime.py --configs MODE N ROUNDS "NAME" "NAME" ...
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from _common import alternated, main_or_tables, markdown, ROOT, save, \
    write_random_scenario
import numpy as np
from swarm_bringup.bag import read_messages
from swarm_bringup.processes import process_usage, ros_environment
from swarm_ros_common import codec
from swarm_teleop_core import topics

BASELINE = 'c55746b'
PREVIOUS = '1c132c1'
BUILDS = {BASELINE: Path(tempfile.gettempdir()) / 'swarm_runtime_baseline',
          PREVIOUS: Path(tempfile.gettempdir()) / 'swarm_runtime_previous'}
SIZES = (6, 12, 24, 48)
CONFIGS = {
    'before': None,
    'wire, 1/proc, single': ['--slaves-per-process', '1', '--executor', 'single'],
    'wire, 1/proc, events': ['--slaves-per-process', '1', '--executor', 'events'],
    'default': [],
    'default, monitor 5': ['--monitor-every', '5'],
    'default, monitoring unstamped': PREVIOUS,
    'default, rt-priority 50': ['--rt-priority', '50'],
}
LOCKSTEP_CONFIGS = {6: list(CONFIGS), 12: ['before', 'default'], 24: ['before', 'default'],
                    48: list(CONFIGS)}
REALTIME_CONFIGS = {6: ['before', 'default', 'default, rt-priority 50'],
                    12: ['before', 'default'],
                    24: ['before', 'default', 'default, monitoring unstamped',
                         'default, rt-priority 50'],
                    48: ['before', 'default', 'default, warn']}
DURATION = {'lockstep': 4.0, 'realtime': 4.0}


def build_commit(commit: str) -> Path:
    """A commit's install/ (built once in a worktree of its own, kept in the temp directory)."""
    base_dir = BUILDS.get(commit, Path(tempfile.gettempdir()) / f'swarm_runtime_{commit}')
    install = base_dir / 'install'
    if (install / '.built').exists():
        return install
    if not base_dir.exists():
        subprocess.run(['git', 'worktree', 'add', '--detach', str(base_dir), commit],
                       cwd=ROOT, check=True, capture_output=True)
    makefile = base_dir / 'Makefile'
    if makefile.exists() and 'install/.built' in makefile.read_text():
        # the commit's own build (the interface package needs the Makefile's environment),
        # on this checkout's virtual environment, which it must not reinstall (-o)
        if not (base_dir / '.venv').exists():
            (base_dir / '.venv').symlink_to(ROOT / '.venv')
        subprocess.run(['make', '-C', str(base_dir), '-o', '.venv/.installed', 'install/.built'],
                       check=True, capture_output=True)
    else:
        venv = ROOT / '.venv' / 'bin' / 'activate'
        subprocess.run(['bash', '-c', f'source {venv} && colcon --log-base log build '
                        '--base-paths src --build-base build --install-base install --metas '
                        'colcon.meta'], cwd=base_dir, check=True, capture_output=True)
    (install / '.built').touch()
    return install


def role(cmdline: str) -> str | None:
    if 'world_sim' in cmdline:
        return 'world'
    if 'slave_group' in cmdline or '/swarm_slave_node/slave' in cmdline:
        return 'slaves'
    if 'master_bridge' in cmdline:
        return 'bridge'
    if 'swarm_bringup/experiment' in cmdline:
        return 'runner'
    return None


def descendants(root: int) -> dict[int, str]:
    """pid -> command line of ``root`` and every process below it."""
    parents, commands = {}, {}
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
                commands[int(entry.name)] = (entry / 'cmdline').read_bytes().replace(
                    b'\0', b' ').decode(errors='replace')
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(')', 1)[1].split()[1])
    found, frontier = {root}, [root]
    while frontier:
        pid = frontier.pop()
        children = [p for p, parent in parents.items() if parent == pid and p not in found]
        found.update(children)
        frontier += children
    return {pid: commands.get(pid, '') for pid in found}


def run(install: Path, scenario: Path, mode: str, extra: list[str]) -> dict:
    """One experiment; per-role CPU samples and the bag's step times."""
    domain = 1 + (os.getpid() + int(time.time())) % 100
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        command = (f'source {install}/setup.bash && exec {install}/swarm_bringup/lib/'
                   f'swarm_bringup/experiment {scenario} --out {out} --no-plots --mode {mode} '
                   f'--domain-id {domain} --timeout 900 ' + ' '.join(extra))
        proc = subprocess.Popen(['bash', '-c', command], env=ros_environment(domain),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        samples: list[tuple[float, dict[str, float]]] = []
        peak: dict[int, float] = {}
        while proc.poll() is None:
            cpu: dict[str, float] = {}
            for pid, cmd in descendants(proc.pid).items():
                name, usage = role(cmd), process_usage(pid)
                if name and usage:
                    cpu[name] = cpu.get(name, 0.0) + usage['cpu_s']
                    peak[pid] = max(peak.get(pid, 0.0), usage['peak_rss_mib'])
            samples.append((time.time(), cpu))
            time.sleep(0.25)
        stderr = proc.stderr.read()
        if proc.returncode != 0:
            raise SystemExit(f'{scenario.name} {mode} {extra}: run failed:\n{stderr[-2000:]}')
        metrics = json.loads((out / 'metrics.json').read_text())
        steps, walls = [], []
        counts: dict[str, int] = {}
        states: dict[tuple[str, int], tuple[float, ...]] = {}
        for topic, _type, wall_time, msg in read_messages(out / 'run.mcap'):
            counts[topic] = counts.get(topic, 0) + 1
            if topic.endswith('/odom'):  # a re-sent step repeats its state: one per stamp
                p, v = msg.pose.pose.position, msg.twist.twist.linear
                states[(topic, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)] = (
                    p.x, p.y, p.z, v.x, v.y, v.z)
            if topic == topics.resolve(topics.ROOT, topics.WORLD_STATUS):
                steps.append(codec.decode_world_status(msg)['step'])  # any version's bag
                walls.append(wall_time / 1e9)
    return {'metrics': metrics, 'samples': samples, 'steps': np.array(steps),
            'walls': np.array(walls), 'counts': counts, 'memory_mib': sum(peak.values()),
            'extra': extra, 'trajectory_digest': trajectory_digest(states),
            'final_digest': trajectory_digest(final_states(states)),
            'states_recorded': len(states)}


def final_states(states: dict[tuple[str, int], tuple[float, ...]]
                 ) -> dict[tuple[str, int], tuple[float, ...]]:
    """Each slave's last state (the world waits for every subscriber's acknowledgement of it
    before it exits, so every run's bag has it, where a loaded recorder may lose others)."""
    last: dict[str, int] = {}
    for topic, stamp in states:
        last[topic] = max(stamp, last.get(topic, stamp))
    return {(topic, stamp): states[(topic, stamp)] for topic, stamp in last.items()}


def trajectory_digest(states: dict[tuple[str, int], tuple[float, ...]]) -> str:
    """SHA-256 of every slave state of the run (topic, stamp, position, velocity as their
    exact doubles): equal digests are bit-identical trajectories."""
    digest = hashlib.sha256()
    for key in sorted(states):
        digest.update(f'{key[0]} {key[1]} '.encode())
        digest.update(np.asarray(states[key], dtype='<f8').tobytes())
    return digest.hexdigest()


def handled_per_step(n: int, monitor: int, slave_clock: bool = True) -> dict[str, float]:
    """Messages each role sends or receives per control step (N slaves, monitoring every
    ``monitor`` steps): states, relays, /clock, links, status, markers every 5, forces; with
    ``slave_clock`` every slave also takes /clock (use_sim_time, the runner before 890dd6b)."""
    world_out = n + 2 * (n - 1) + 2 + 1 / monitor + 1 / 5
    slaves_out = n + n / monitor
    bridge_out = 2
    return {'world': world_out + n + 1,
            'slaves': n + 2 * (n - 1) + (n if slave_clock else 0) + slaves_out,
            'runner': world_out + slaves_out + bridge_out}


def per_message(row: dict) -> dict[str, float]:
    """CPU us per message handled, per role."""
    counts = handled_per_step(row['N'], 5 if 'monitor 5' in row['config'] else 1,
                              row.get('slave_clock', True))  # rows written before the key
    return {k: 1e3 * row['cpu_ms_per_step'][k] / counts[k] for k in counts
            if k in row['cpu_ms_per_step']}


def summarise(result: dict, n: int) -> dict:
    m, steps, walls = result['metrics'], result['steps'], result['walls']
    first = int(np.searchsorted(steps, 5))
    t0, t1, k0, k1 = walls[first], walls[-1], steps[first], steps[-1]
    times = np.array([t for t, _ in result['samples']])
    cpu = {}
    for name in ('world', 'slaves', 'bridge', 'runner'):
        series = np.array([c.get(name, np.nan) for _, c in result['samples']])
        ok = np.isfinite(series)
        if ok.sum() < 2 or k1 <= k0:
            continue
        a, b = np.interp([t0, t1], times[ok], series[ok])
        cpu[name] = 1e3 * (b - a) / (k1 - k0)  # CPU ms per step
    return {
        'N': n, 'real_time_factor': m.get('real_time_factor'),
        'wall_per_step_ms': 1e3 * (t1 - t0) / (k1 - k0),
        'cpu_ms_per_step': cpu,
        'control_rate_median_hz': m.get('control_rate_median_hz'),
        'latency_median_ms': m.get('latency_median_ms'),
        'latency_p99_ms': m.get('latency_p99_ms'),
        # the world's share of the latency (builds before 786b601: not measured)
        'publish_median_ms': m.get('publish_median_ms'),
        'publish_p99_ms': m.get('publish_p99_ms'),
        'links_kept': m.get('connectivity_preserved'),
        'max_link': m.get('max_link_distance'),
        'rtf_changes': len(m.get('real_time_factor_changes', [])),
        'min_rtf': min([c['to'] for c in m.get('real_time_factor_changes', [])] or [1.0]),
        'memory_mib': result['memory_mib'],
        'memory_per_slave_mib': result['memory_mib'] / n,
        'trajectory_digest': result.get('trajectory_digest'),
        'final_digest': result.get('final_digest'),
        'states_recorded': result.get('states_recorded'),
        'missed_steps': m.get('missed_steps')}


REALTIME_COLUMNS = ['latency median [ms] (runs in order)', 'p99 [ms]', 'p99 median',
                    'world publishing p99 median [ms]', 'control rate median [Hz]',
                    'links kept']


def realtime_cells(rows: list[dict]) -> list:
    """One configuration's alternated realtime runs, as the cells of REALTIME_COLUMNS."""
    p99 = [r['latency_p99_ms'] for r in rows]
    return [', '.join(f'{r["latency_median_ms"]:.2f}' for r in rows),
            ', '.join(f'{x:.2f}' for x in p99), f'{np.median(p99):.2f}', publishing_p99(rows),
            ', '.join(f'{r["control_rate_median_hz"]:.1f}' for r in rows),
            all(r['links_kept'] for r in rows)]


def publishing_p99(rows: list[dict]) -> str:
    """Median over runs of the world's publishing p99 ('-' for builds that lack it)."""
    values = [r['publish_p99_ms'] for r in rows if r.get('publish_p99_ms') is not None]
    return f'{np.median(values):.2f}' if values else '-'


def alternate(n: int, repeats: int, commit: str = PREVIOUS, mode: str = 'lockstep',
              extra: tuple[str, ...] = ()) -> None:
    """The default (plus runner options ``extra``) against ``commit``'s, alternated
    ``repeats`` times on one scenario: run-to-run noise on a shared machine is larger than
    one lever, so the comparison is of the spreads (bench/results/runtime_ab.md for PREVIOUS
    in lockstep, else runtime_ab_N_COMMIT[_realtime].md)."""
    builds = {'today': ROOT / 'install', commit: build_commit(commit)}
    with tempfile.TemporaryDirectory() as tmp:
        scenario = write_random_scenario(tmp, n, n, duration=DURATION[mode],
                                         push_time=DURATION[mode] / 2)
        rows = alternated(repeats, list(builds), lambda name, k: {
            'mode': mode, 'config': name, 'repeat': k, 'extra': list(extra),
            **summarise(run(builds[name], scenario, mode, list(extra)), n)})
    table = []
    for name in builds:
        mine = [r for r in rows if r['config'] == name]
        cpu = {k: float(np.median([r['cpu_ms_per_step'].get(k, np.nan) for r in mine]))
               for k in ('world', 'slaves', 'runner')}
        cpu_text = f'{cpu["world"]:.2f}, {cpu["slaves"]:.2f}, {cpu["runner"]:.2f}'
        if mode == 'lockstep':
            factors = [1e3 * 0.02 / r['wall_per_step_ms'] for r in mine]
            table.append([name, ', '.join(f'{f:.2f}' for f in factors),
                          f'{np.median(factors):.2f}', cpu_text,
                          ', '.join(f"{r['final_digest'][:12]} ({r['missed_steps']}, "
                                    f"{r['states_recorded']})" for r in mine)])
        else:
            table.append([name, *realtime_cells(mine), cpu_text])
    cpu_header = 'CPU ms/step world, slaves, runner (medians)'
    header = (['build', 'steady real-time factors (runs in order)', 'median', cpu_header,
               'final states digest (missed steps, states in the bag), runs in order']
              if mode == 'lockstep' else
              ['build', *REALTIME_COLUMNS, cpu_header])
    result = ('runtime_ab' if commit == PREVIOUS and mode == 'lockstep' and not extra else
              f'runtime_ab_{n}_{commit}' + ('' if mode == 'lockstep' else f'_{mode}')
              + ''.join(f'_{word.strip("-")}' for word in extra))
    options = f' {mode} {" ".join(extra)}'.rstrip() if mode != 'lockstep' or extra else ''
    identical = ''
    if mode == 'lockstep':
        # a missed step (a force not in within step_timeout: a loaded machine) takes the
        # step without it, which changes the trajectory; runs without one must be identical
        clean = [r for r in rows if r['missed_steps'] == 0]
        same = len({r['final_digest'] for r in clean}) == 1
        identical = (f'\n\nThe final states (every slave\'s, exact doubles) bit-identical '
                     f'across the {len(clean)} runs (both builds) without a missed step: '
                     f'{"yes" if same else "NO"}. (A loaded recorder may lose a state on the '
                     f'way, so the digest of every state is not compared.)')
    save(result, rows, f'N = {n}, {mode}, h = 20 ms, {DURATION[mode]:g} s, {repeats} '
         f'alternated pairs{", options " + " ".join(extra) if extra else ""}\n\n'
         + markdown(header, table) + identical,
         f'source install/setup.bash && .venv/bin/python bench/bench_runtime.py --ab {n} '
         f'{repeats} {commit}{options}')


def alternate_configs(mode: str, n: int, repeats: int, names: list[str]) -> None:
    """Today's build under configurations of CONFIGS, alternated ``repeats`` times on one
    scenario (bench/results/runtime_configs_MODE_N.md)."""
    with tempfile.TemporaryDirectory() as tmp:
        scenario = write_random_scenario(tmp, n, n, duration=DURATION[mode],
                                         push_time=DURATION[mode] / 2)
        rows = alternated(repeats, names, lambda name, k: {
            'mode': mode, 'config': name, 'repeat': k, 'slave_clock': False,
            **summarise(run(ROOT / 'install', scenario, mode, CONFIGS[name]), n)})
    table = [[name, *realtime_cells([r for r in rows if r['config'] == name])]
             for name in names]
    quoted = ' '.join(f'"{name}"' for name in names)
    save(f'runtime_configs_{mode}_{n}', rows,
         f'N = {n}, {mode}, h = 20 ms, {DURATION[mode]:g} s, {repeats} alternated rounds\n\n'
         + markdown(['configuration', *REALTIME_COLUMNS], table),
         f'source install/setup.bash && .venv/bin/python bench/bench_runtime.py --configs '
         f'{mode} {n} {repeats} {quoted}')


def main() -> None:
    if sys.argv[1:2] == ['--ab']:
        # --ab N ROUNDS [COMMIT [MODE [RUNNER OPTIONS...]]]
        words = sys.argv[4:]
        alternate(int(sys.argv[2]), int(sys.argv[3]), words[0] if words else PREVIOUS,
                  words[1] if len(words) > 1 else 'lockstep', tuple(words[2:]))
        return
    if sys.argv[1:2] == ['--configs']:
        alternate_configs(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5:])
        return
    builds = {commit: build_commit(commit) for commit in BUILDS}
    current = ROOT / 'install'
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for mode, plan in (('lockstep', LOCKSTEP_CONFIGS), ('realtime', REALTIME_CONFIGS)):
            for n in SIZES:
                scenario = write_random_scenario(tmp, n, n, duration=DURATION[mode],
                                                 push_time=DURATION[mode] / 2)
                for name in plan[n]:
                    if name == 'default, warn':
                        install, extra = current, ['--on-overload', 'warn']
                    elif CONFIGS[name] is None:
                        install, extra = builds[BASELINE], []
                    elif isinstance(CONFIGS[name], str):
                        install, extra = builds[CONFIGS[name]], []
                    else:
                        install, extra = current, CONFIGS[name]
                    row = {'mode': mode, 'config': name,
                           'slave_clock': install != current,  # older builds: use_sim_time
                           **summarise(run(install, scenario, mode, extra), n)}
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    save('runtime', rows, tables(rows),
         'source install/setup.bash && .venv/bin/python bench/bench_runtime.py')


def tables(rows: list[dict]) -> str:
    """The markdown tables of the README (also: ``bench_runtime.py --tables`` from the JSON).
    Real-time factors are steady-state ones: h / wall time per step, start-up excluded."""
    lock = [r for r in rows if r['mode'] == 'lockstep']
    before = {r['N']: r for r in lock if r['config'] == 'before'}

    def rtf(r: dict) -> float:
        return 20.0 / r['wall_per_step_ms']

    def cpu(r: dict, k: str) -> str:
        return f"{r['cpu_ms_per_step'].get(k, float('nan')):.2f}"

    def publishing(r: dict) -> str:
        if r.get('publish_median_ms') is None:
            return '-'
        return f"{r['publish_median_ms']:.3g} / {r['publish_p99_ms']:.3g}"

    table = '### Lockstep\n\n' + markdown(
        ['N', 'configuration', 'real-time factor', 'x before', 'wall/step [ms]',
         'CPU ms/step world', 'slaves', 'bridge', 'runner+recorder', 'memory [MiB]',
         'per slave [MiB]', 'links kept'],
        [(r['N'], r['config'], rtf(r), f"{rtf(r) / rtf(before[r['N']]):.2f}",
          r['wall_per_step_ms'], cpu(r, 'world'), cpu(r, 'slaves'), cpu(r, 'bridge'),
          cpu(r, 'runner'), r['memory_mib'], r['memory_per_slave_mib'], r['links_kept'])
         for r in lock])
    table += ('\n\nCPU per message handled [us] (lockstep: CPU per step / messages sent and '
              'received per step)\n\n')
    table += markdown(['N', 'configuration', 'world', 'slaves', 'runner+recorder'],
                      [(r['N'], r['config'],
                        *(f"{per_message(r).get(k, float('nan')):.1f}"
                          for k in ('world', 'slaves', 'runner'))) for r in lock])
    real = [r for r in rows if r['mode'] == 'realtime']
    table += '\n\n### Realtime\n\n' + markdown(
        ['N', 'configuration', 'control rate median [Hz]', 'of 50 Hz', 'run real-time factor',
         'lowest factor (slow)', 'factor changes', 'latency median / p99 [ms]',
         'of which world publishing median / p99 [ms]', 'CPU ms/step world / slaves / runner',
         'links kept', 'max link [m]', 'memory [MiB]'],
        [(r['N'], r['config'], r['control_rate_median_hz'],
          f"{100 * (r['control_rate_median_hz'] or 0) / 50:.0f}%", r['real_time_factor'],
          r['min_rtf'], r['rtf_changes'],
          f"{r['latency_median_ms']:.3g} / {r['latency_p99_ms']:.3g}", publishing(r),
          f"{cpu(r, 'world')} / {cpu(r, 'slaves')} / {cpu(r, 'runner')}", r['links_kept'],
          r['max_link'], r['memory_mib']) for r in real])
    return table


if __name__ == '__main__':
    main_or_tables('runtime', tables, main)

"""Discovery at scale across hosts: Fast DDS simple discovery against the discovery server,
side by side in one run.

Random planar trees of N = 24 and 48 slaves over 4 emulated hosts (``--hosts 4``: the world,
bridge, recorder and, with ``--discovery server``, the server on host 0; the slaves in three
blocks on hosts 1-3, 3 slaves per process), in lockstep and in realtime, each case a few
seconds of sim time. The network forwards multicast, so both modes work; what differs is
how the participants find each other.

Reported per run (``metrics.json``'s ``startup`` and ``hosts``):

- start-up: wall seconds from the runner starting the processes until the recorder had
  discovered a publisher of every topic, and until the first step (every subscription
  matched: the world takes step 0 only when each state topic has its slave and the
  recorder, and each slave computes only once its outputs are matched);
- discovery traffic: bytes and packets through the hosts' interfaces (kernel counters, rx +
  tx summed over the hosts) from the start of the processes until the first step, when no
  data flows yet; and the traffic per second after it (data and discovery together: the
  data of both modes is the same per step);
- lockstep real-time factor, realtime pose -> force latency p99 (at the recorder).

And one run with the server in which a slave host goes down and comes back.

Run (as root): source install/setup.bash && .venv/bin/python bench/bench_fleet.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import threading
import time

from _common import markdown, save, write_random_scenario
import numpy as np

COMMAND = 'source install/setup.bash && .venv/bin/python bench/bench_fleet.py'
HOSTS = 4
PER_PROCESS = 3
DURATION = {'lockstep': 3.0, 'realtime': 4.0}


def domain_of(k: int) -> int:
    return 76 + k % 4  # this bench's own domains (and network namespaces)


def run_case(scenario: Path, n: int, mode: str, discovery: str, k: int) -> dict:
    """One run of the experiment runner; its figures as a row."""
    from swarm_bringup.processes import executable, ros_environment
    from swarm_bringup.rundata import load_recorded_run
    domain = domain_of(k)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
                str(out), '--no-plots', '--domain-id', str(domain), '--mode', mode,
                '--duration', str(DURATION[mode]), '--hosts', str(HOSTS),
                '--slaves-per-process', str(PER_PROCESS), '--discovery', discovery,
                '--startup-timeout', '150']
        done = subprocess.run(args, capture_output=True, text=True,
                              env=ros_environment(domain), timeout=1800)
        if done.returncode != 0:
            raise SystemExit(f'N = {n} {mode} {discovery}: run failed:\n{done.stderr[-2000:]}')
        m = json.loads((out / 'metrics.json').read_text())
        _s, _d, data = load_recorded_run(out / 'run.mcap')
        joined = np.concatenate(list(data.answer_latencies().values()))
    start = m['startup']
    before = {what: sum(h[what] for h in start['traffic'].values())
              for what in ('rx_bytes', 'tx_bytes', 'rx_packets', 'tx_packets')}
    total = {what: sum(h[what] for h in m['hosts'].values()) for what in before}
    after_s = start['stopped_s'] - start['first_step_s']
    return {'n': n, 'mode': mode, 'discovery': discovery, 'hosts': HOSTS,
            'processes': len(m['processes']), 'links_kept': m['connectivity_preserved'],
            'samples': m['samples'], 'missed_steps': m['missed_steps'],
            'processes_started_s': start['processes_started_s'],
            'publishers_seen_s': start['publishers_seen_s'],
            'first_step_s': start['first_step_s'],
            'startup_kB': (before['rx_bytes'] + before['tx_bytes']) / 1e3,
            'startup_packets': before['rx_packets'] + before['tx_packets'],
            'after_kB_per_s': (total['rx_bytes'] + total['tx_bytes'] - before['rx_bytes']
                               - before['tx_bytes']) / 1e3 / after_s,
            'after_packets_per_s': (total['rx_packets'] + total['tx_packets']
                                    - before['rx_packets'] - before['tx_packets']) / after_s,
            'after_kB_per_step': (total['rx_bytes'] + total['tx_bytes'] - before['rx_bytes']
                                  - before['tx_bytes']) / 1e3 / max(1, m['samples']),
            'real_time_factor': m.get('real_time_factor'),
            'latency_p99_ms': float(np.percentile(joined, 99)),
            'latency_median_ms': float(np.median(joined)),
            'world_latency_p99_ms': m.get('latency_p99_ms')}


UNPLUG_AT, DOWN_UP_DURATION = 12.0, 20.0  # sim seconds: unplugged once nearly at rest


def host_down_and_up(scenario: Path, k: int) -> dict:
    """With the server, lockstep: unplug slave host 3 at t = 12 s (the swarm nearly at rest:
    cut-off slaves drift at their last velocity), plug it back 3 s after the world has given
    up on its slaves, and measure how long until they are back."""
    from swarm_bringup.processes import executable, ros_environment
    domain = domain_of(k)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'out'
        args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
                str(out), '--no-plots', '--domain-id', str(domain),
                '--duration', str(DOWN_UP_DURATION),
                '--hosts', str(HOSTS), '--slaves-per-process', str(PER_PROCESS),
                '--discovery', 'server', '--tolerate-slave-death', '--startup-timeout', '150']
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, env=ros_environment(domain))
        lines: list[tuple[float, str]] = []
        reader = threading.Thread(target=lambda: [lines.append((time.monotonic(), line))
                                                  for line in proc.stdout], daemon=True)
        reader.start()

        def wait_for(test, what: str, after: float = 0.0, timeout: float = 300) -> float:
            """Wall time of the first progress line after ``after`` that passes ``test``."""
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                for when, line in list(lines):
                    if when > after and line.startswith('t =') and test(line):
                        return when
                time.sleep(0.05)
            proc.kill()
            raise SystemExit(f'host down/up: no progress line with {what}')

        def sim(line: str) -> float:
            return float(re.match(r'^t = +([0-9.]+) /', line).group(1))

        wait_for(lambda line: sim(line) > UNPLUG_AT, f't > {UNPLUG_AT:g} s')
        subprocess.run(['ip', '-n', f'swarm{domain}-net', 'link', 'set', 'h3', 'down'],
                       check=True)
        unplugged = time.monotonic()
        wait_for(lambda line: 'absent' in line, 'absent slaves', unplugged)
        time.sleep(3.0)
        subprocess.run(['ip', '-n', f'swarm{domain}-net', 'link', 'set', 'h3', 'up'],
                       check=True)
        plugged = time.monotonic()
        back = wait_for(lambda line: 'absent' not in line, 'no absent slave', plugged)
        proc.wait(timeout=600)
        m = json.loads((out / 'metrics.json').read_text())
    reports = m['neighbour_reports']
    return {'n': len(m['final_positions']), 'discovery': 'server',
            'exit_code': proc.returncode, 'complete': m['complete'],
            'events': [(e['event'], e.get('host')) for e in m['events']],
            'unplugged_wall_s': round(plugged - unplugged, 2),
            'back_after_plug_wall_s': None if back is None else round(back - plugged, 2),
            'neighbours_lost': sum(r['status'] == 'lost' for r in reports),
            'neighbours_back': sum(r['status'] == 'back' for r in reports),
            'links_kept': m['connectivity_preserved']}


def main() -> int:
    if os.geteuid() != 0:
        print('bench_fleet: needs root (network namespaces)', file=sys.stderr)
        return 2
    only = sys.argv[1:]  # e.g. "24" to run only N = 24; "down-up": that case again alone
    if only == ['down-up']:
        from _common import RESULTS
        saved = json.loads((RESULTS / 'fleet.json').read_text())
        rows = [r for r in saved['rows'] if 'host_down_and_up' not in r]
        with tempfile.TemporaryDirectory() as tmp:
            down_up = host_down_and_up(write_random_scenario(
                Path(tmp), 24, seed=5, push_time=1.0, duration=4.0), 0)
        print(json.dumps(down_up), flush=True)
        save('fleet', rows + [{'host_down_and_up': down_up}],
             tables({'rows': rows, 'down_up': down_up}), saved['command'])
        return 0
    rows = []
    k = 0
    with tempfile.TemporaryDirectory() as tmp:
        scenarios = {n: write_random_scenario(Path(tmp), n, seed=5, push_time=1.0,
                                              duration=4.0) for n in (24, 48)}
        for n in (24, 48):
            if only and str(n) not in only:
                continue
            for mode in ('lockstep', 'realtime'):
                for discovery in ('simple', 'server'):
                    rows.append(run_case(scenarios[n], n, mode, discovery, k))
                    k += 1
                    print(json.dumps(rows[-1]), flush=True)
        down_up = host_down_and_up(scenarios[24], k)
        print(json.dumps(down_up), flush=True)
    table = tables({'rows': rows, 'down_up': down_up})
    save('fleet', rows + [{'host_down_and_up': down_up}], table, COMMAND)
    return 0


def tables(saved: dict) -> str:
    rows = saved['rows']
    table = markdown(
        ['N', 'mode', 'discovery', 'processes', 'links kept',
         'publishers seen / first step [s]', 'start-up traffic [kB, packets]',
         'after: kB/s, packets/s', 'after: kB per step', 'real-time factor',
         'realtime latency p99 at the recorder / the world [ms]'],
        [[r['n'], r['mode'], r['discovery'], r['processes'], r['links_kept'],
          f"{r['publishers_seen_s']:.1f} / {r['first_step_s']:.1f}",
          f"{r['startup_kB']:.0f}, {r['startup_packets']}",
          f"{r['after_kB_per_s']:.0f}, {r['after_packets_per_s']:.0f}",
          f"{r['after_kB_per_step']:.1f}", r['real_time_factor'], *latency_cells(r)]
         for r in rows])
    d = saved['down_up']
    return (table + f"\n\nHost 3 down and up with the server (N = {d['n']}, lockstep, "
            f"{DOWN_UP_DURATION:g} s, unplugged at t = {UNPLUG_AT:g} s, "
            f"--tolerate-slave-death): unplugged {d['unplugged_wall_s']} s, slaves back "
            f"{d['back_after_plug_wall_s']} s (wall) after the cable; events {d['events']}; "
            f"neighbour reports: {d['neighbours_lost']} lost, {d['neighbours_back']} back; "
            f"exit code {d['exit_code']}, links kept {d['links_kept']}")


def latency_cells(r: dict) -> list[str]:
    """Realtime only: the pose -> force latency p99 at the recorder and at the world."""
    if r['mode'] != 'realtime':
        return ['-']
    return [f"{r['latency_p99_ms']:.1f} / {r['world_latency_p99_ms']:.1f}"]


if __name__ == '__main__':
    sys.exit(main())

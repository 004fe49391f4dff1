"""The swarm on one host against the same swarm spread over emulated hosts, side by side.

Each configuration runs the real system with the experiment runner (8-slave scenario
``config/scenarios/eight_hosts.yaml``, h = 20 ms; and a random 24-slave tree), in lockstep
and in realtime:

- ``1 host``: every process on this machine's loopback (the default);
- ``3 hosts``: ``--hosts 3``, the world, bridge and recorder on host 0 and the slaves in two
  blocks on hosts 1 and 2, each host a network namespace on a private bridge, DDS over UDP.

Reported per run: whether every link was kept, the real-time factor, the median control
rate, the pose -> force latency (median and p99, measured at the recorder, overall and per
host, the first 5 steps left out; and as the world measures it, state published -> first
force for it, over every slave), and the bytes that crossed the slave hosts' interfaces per
step. The namespaces add veth + bridge hops and UDP instead of shared memory; the kernel here
has no netem, so no link delay or loss is added (the world's fault injection covers those).

Run (idle machine, as root): source install/setup.bash && .venv/bin/python bench/bench_hosts.py
"""

from __future__ import annotations

import os
from pathlib import Path
import sys
import tempfile

from _common import experiment, markdown, ROOT, save, write_random_scenario
import numpy as np

COMMAND = 'source install/setup.bash && .venv/bin/python bench/bench_hosts.py'


def latency(out: Path, slaves: list[int] | None = None) -> tuple[float, float]:
    """Median and p99 [ms] of the recorded pose -> force latency (of ``slaves``, 1-based)."""
    from swarm_bringup.rundata import load_recorded_run
    _scenario, _design, data = load_recorded_run(out / 'run.mcap')
    values = [v for i, v in data.answer_latencies().items()
              if slaves is None or i + 1 in slaves]
    joined = np.concatenate(values)
    return float(np.median(joined)), float(np.percentile(joined, 99))


def main() -> int:
    if os.geteuid() != 0:
        print('bench_hosts: needs root (network namespaces)', file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        scenarios = [ROOT / 'config' / 'scenarios' / 'eight_hosts.yaml',
                     write_random_scenario(Path(tmp), 24, seed=3, push_time=4.0, duration=10.0)]
        for scenario in scenarios:
            for mode in ('lockstep', 'realtime'):
                for hosts in (1, 3):
                    extra = ['--mode', mode, '--duration', '10']
                    if hosts > 1:
                        extra += ['--hosts', str(hosts)]
                    with experiment(scenario, *extra) as (m, out):
                        median, p99 = latency(out)
                        row = {'scenario': m['scenario'], 'n': len(m['final_positions']),
                               'mode': mode, 'hosts': hosts,
                               'links_kept': m['connectivity_preserved'],
                               'real_time_factor': m.get('real_time_factor'),
                               'control_rate_median_hz': m.get('control_rate_median_hz'),
                               'latency_median_ms': median, 'latency_p99_ms': p99,
                               'world_latency_median_ms': m.get('latency_median_ms'),
                               'world_latency_p99_ms': m.get('latency_p99_ms')}
                        if hosts > 1:
                            steps = m['samples']
                            row['per_host'] = {
                                k: {'latency_median_ms': h['latency_median_ms'],
                                    'latency_p99_ms': h['latency_p99_ms'],
                                    'bytes_per_step': (h['rx_bytes'] + h['tx_bytes']) / steps}
                                for k, h in m['hosts'].items() if h['slaves']}
                        rows.append(row)
                        print(row, flush=True)
    table = markdown(
        ['N', 'mode', 'hosts', 'links kept', 'real-time factor', 'control rate [Hz]',
         'latency at the recorder, median / p99 [ms]',
         'latency at the world, median / p99 [ms]',
         'per slave host: median / p99 [ms], kB per step'],
        [[r['n'], r['mode'], r['hosts'], r['links_kept'], r['real_time_factor'],
          r['control_rate_median_hz'],
          f"{r['latency_median_ms']:.2f} / {r['latency_p99_ms']:.2f}",
          f"{r['world_latency_median_ms']:.2f} / {r['world_latency_p99_ms']:.2f}",
          '; '.join(f"h{k}: {h['latency_median_ms']:.2f} / {h['latency_p99_ms']:.2f}, "
                    f"{h['bytes_per_step'] / 1e3:.1f}" for k, h in r.get('per_host', {}).items())
          or '-'] for r in rows])
    save('hosts', rows, table, COMMAND)
    return 0


if __name__ == '__main__':
    sys.exit(main())

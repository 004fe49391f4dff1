"""Run every benchmark in turn (``make bench``); results land in bench/results/."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

HERE = Path(__file__).resolve().parent
for script in ('bench_core.py', 'bench_suite.py', 'bench_period.py', 'bench_latency.py',
               'bench_faults.py', 'bench_delay.py', 'bench_runtime.py', 'bench_profile.py',
               'bench_hosts.py', 'bench_fleet.py', 'bench_stalls.py'):
    if script in ('bench_hosts.py', 'bench_fleet.py') and os.geteuid() != 0:
        print(f'== {script}: skipped, it needs root (network namespaces)', flush=True)
        continue
    print(f'== {script}', flush=True)
    subprocess.run([sys.executable, str(HERE / script)], check=True)

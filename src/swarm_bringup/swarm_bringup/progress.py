"""What the runner shows while a run goes on: one status line, and draining the recorder."""

from __future__ import annotations

import sys
import time

from typing import Any
from swarm_teleop_core.scenario import Scenario

from .recorder import Recorder
from .rundata import RunData


def drain(executor: Any, recorder: Recorder, quiet: float,
          limit: float = 3.0) -> None:
    """Handle every pending message; with ``quiet`` > 0, until none came for that long (at
    most ``limit`` seconds)."""
    last_count, last_change = -1, time.monotonic()
    deadline = last_change + limit
    while time.monotonic() < deadline:
        for _ in range(500):
            before = recorder.received
            executor.spin_once(timeout_sec=0.0 if quiet == 0.0 else 0.01)
            if recorder.received == before:
                break
        if quiet == 0.0:
            executor.spin_once(timeout_sec=0.01)
            return
        if recorder.received != last_count:
            last_count, last_change = recorder.received, time.monotonic()
        elif time.monotonic() - last_change > quiet:
            return


class Progress:
    """One status line: sim time, links in range, smallest margin, missed steps, wall time
    and, when the world takes some for absent, how many slaves."""

    def __init__(self, scenario: Scenario, stream=sys.stdout) -> None:
        self.scenario = scenario
        self.stream = stream
        self.tty = stream.isatty()
        self.last = 0.0

    def show(self, data: RunData, wall: float, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < (0.25 if self.tty else 2.0):
            return
        self.last = now
        sim = data.last_status.get('sim_time', 0.0)
        links = data.last_links
        if links is not None and len(links):
            in_range = int(links[:, 2].sum())
            margin = f'{links[:, 1].min():.3f}'
        else:
            in_range, margin = 0, '-'
        line = (f't = {sim:7.2f} / {self.scenario.duration:.2f} s | links in range '
                f'{in_range}/{len(self.scenario.tree.edges)} | smallest margin {margin} m | '
                f'missed steps {int(data.last_status.get("missed_steps", 0))} | '
                f'wall {wall:6.1f} s')
        absent = int(data.last_status.get('absent_slaves', 0))
        if absent:
            line += f' | absent {absent}'
        if self.tty:
            self.stream.write('\r' + line)
        else:
            self.stream.write(line + '\n')
        self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()

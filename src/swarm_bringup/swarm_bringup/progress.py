"""What the runner shows while a run goes on: one status line, and draining the recorder."""

from __future__ import annotations

import sys
import time

from typing import Any, Callable

import numpy as np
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
    """One status line: sim time, links in range, the smallest margin so far (over the run,
    not the current one), missed steps, wall time, how many slaves the world takes for absent
    when some are and, in a driven session, the operator's command against f_bar."""

    def __init__(self, scenario: Scenario, stream=sys.stdout,
                 duration: float | None = None, from_start: bool = False) -> None:
        self.scenario = scenario
        # a plant's run clock counts from its epoch: t from the run's start (``RunData
        # .start_ns``, set once the start signal went out), 0 until then
        self.from_start = from_start
        self.stream = stream
        self.tty = stream.isatty()
        self.last = 0.0
        self.duration = scenario.duration if duration is None else duration  # 0: open-ended
        self.smallest_margin = float('inf')
        # the operator's command, in a driven session (called when the line is drawn)
        self.command: Callable[[], str] | None = None

    def watch(self, data: RunData, links: np.ndarray | None) -> None:
        """The run's smallest margin: the world's own count over every step
        (``smallest_margin`` in /world/status), else the newest link table's (a world of an
        older build)."""
        counted = data.last_status.get('smallest_margin')
        if counted is not None and np.isfinite(counted):
            self.smallest_margin = min(self.smallest_margin, float(counted))
        elif links is not None and len(links):
            self.smallest_margin = min(self.smallest_margin, float(links[:, 1].min()))

    def show(self, data: RunData, wall: float, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < (0.25 if self.tty else 2.0):
            return
        self.last = now
        sim = data.last_status.get('sim_time', 0.0)
        if self.from_start:
            sim = sim - data.start_ns / 1e9 if data.start_ns else 0.0
        links = data.last_links  # decoded here only: the loop must not slow the recorder
        self.watch(data, links)
        margin = f'{self.smallest_margin:.3f}' if self.smallest_margin < float('inf') else '-'
        until = f'{self.duration:.2f} s' if self.duration > 0 else 'open'
        if links is not None and len(links):
            in_range = f'links in range {int(links[:, 2].sum())}/{len(self.scenario.tree.edges)}'
        else:  # no link table yet: the nodes are starting, nothing is out of range
            in_range = 'starting: waiting for the world'
        line = (f't = {sim:7.2f} / {until} | {in_range} | smallest margin {margin} '
                f'{self.scenario.unit} | '
                f'missed steps {int(data.last_status.get("missed_steps", 0))} | '
                f'wall {wall:6.1f} s')
        absent = int(data.last_status.get('absent_slaves', 0))
        if absent:
            line += f' | absent {absent}'
        factor = data.last_status.get('real_time_factor')
        if factor is not None and factor == factor and factor < 0.99:  # not NaN: realtime
            line += f' | real-time factor {factor:.2f}'
        safety = data.safety_status
        if safety is not None and safety.stopped:
            line += f' | E-STOP: {safety.reason}'
        elif safety is not None and safety.operator_scale < 1.0:
            line += f' | operator force x{safety.operator_scale:.2f} (margin)'
        if self.command is not None:
            line += f' | {self.command()}'
        if self.tty:
            self.stream.write('\r\x1b[K' + line)
        else:
            self.stream.write(line + '\n')
        self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()

"""E-stop latency on emulated hardware: in driven sessions (``experiment --plant emulated
--drive twist`` on config/scenarios/unicycles.yaml, pushed at f_bar), ROUNDS motion-capture
dropouts of 1 s (robots 2, 3, 4 in turn), each followed by a resume once the robot is back.
One session per ``--stale-frames`` setting, side by side in one run: 0 (the watchdog's
``pose_stale`` rule alone, on the bridges' states: the path before the bridges' fast stop),
5 (the emulated default) and 3 (the target's 3 frames).

Latency = wall time from the fault's start (the run-clock time from which the emulator drops
the body's frames: the first missed frame is captured then) to the LAST robot's first zero
command of the stop, from the stamps the processes write themselves: the bridges' own
``cmd_vel`` header stamps (system clock at publication), the watchdog's ``stopped_at_wall``
(``time.time()`` at the trip) and the run's clock epoch; not the recorder's receipt. Split
into detection (fault to the watchdog's trip) and delivery (trip to the last zero command).
Target: 3 motion-capture frames plus one control period, 50 ms at 100 Hz and h = 20 ms.

    source install/setup.bash && .venv/bin/python bench/bench_estop.py [ROUNDS [K ...]]
"""

from __future__ import annotations

from pathlib import Path
import sys
import tempfile

import _common  # noqa: F401  (import paths)
import numpy as np

sys.path.insert(0, str(_common.ROOT))
from swarm_bringup.bag import read_metadata  # noqa: E402
from swarm_teleop_core import topics  # noqa: E402
from tests.integration.test_safety_emulated import _commands, Driven, SECOND  # noqa: E402

NAME = 'estop'
TARGET_MS = 50.0


SETTINGS = (0, 5, 3)  # --stale-frames of the sessions


def measure(rounds: int, out: Path, stale_frames: int) -> list[dict]:
    run = Driven(out, '--stale-frames', str(stale_frames))
    trips = []
    try:
        run.started()
        run.settle()  # a stop at start-up on a starved machine: resumed first
        for k in range(rounds):
            robot = 2 + k % 3
            start, end = run.inject(robot, 'dropout', 1.0)
            status = run.stopped()
            trips.append({'stale_frames': stale_frames, 'round': k, 'robot': robot,
                          'fault_start_ns': start,
                          'rule': status.rule, 'slaves': list(status.slaves),
                          'stopped_at_wall': status.stopped_at_wall})
            run.spin_until(lambda: run.run_clock() >= end + SECOND // 2, 'the robot back')
            answer, _, resumed = run.call(topics.SAFETY_RESUME)
            if not answer.success:
                raise SystemExit(f'round {k}: resume refused: {answer.message}')
            trips[-1]['resumed_ns'] = resumed
            run.spin_until(lambda: not run.status[-1].stopped, 'the resume')
            run.settle(1.5)
    finally:
        code = run.end()
    if code != 0:
        raise SystemExit(f'the session failed ({code}):\n{run.session.output()[-2000:]}')
    path = out / 'run.mcap'
    epoch = int(read_metadata(path)['run']['clock_epoch_ns'])
    commands = _commands(path, epoch)
    rows = []
    for trip in trips:
        start, resumed = trip['fault_start_ns'], trip['resumed_ns']
        zeros = []
        for robot, cmd in commands.items():
            t, moving = cmd[:, 0], (cmd[:, 1] != 0) | (cmd[:, 2] != 0)
            window = np.flatnonzero((t >= start) & (t < resumed))
            # the first zero command from which this robot stays stopped until the resume
            last_moving = [i for i in window if moving[i]]
            first = window[0] if not last_moving else last_moving[-1] + 1
            zeros.append(int(t[first]))
        trip_ns = int(round(trip['stopped_at_wall'] * 1e9)) - epoch
        rows.append({**trip, 'latency_ms': (max(zeros) - start) / 1e6,
                     'detection_ms': (trip_ns - start) / 1e6,
                     'delivery_ms': (max(zeros) - trip_ns) / 1e6})
        print(rows[-1], flush=True)
    return rows


def tables(rows: list[dict]) -> str:
    settings = sorted({r.get('stale_frames', 0) for r in rows},
                      key=lambda k: (SETTINGS.index(k) if k in SETTINGS else len(SETTINGS), k))
    lines, counts = [], []
    for k in settings:
        mine = [r for r in rows if r.get('stale_frames', 0) == k]
        right = [r for r in mine if r['rule'] == 'pose_stale' and r['slaves'] == [r['robot']]]
        lat, det, dlv = (np.array([r[key] for r in right]) for key in
                         ('latency_ms', 'detection_ms', 'delivery_ms'))
        name = 'watchdog only (0)' if k == 0 else f'bridges, {k} frames'
        if right:
            lines += [[name, 'fault -> last robot\'s zero command', float(np.median(lat)),
                       float(lat.max())],
                      ['', '  detection (fault -> trip)', float(np.median(det)),
                       float(det.max())],
                      ['', '  delivery (trip -> last zero command)', float(np.median(dlv)),
                       float(dlv.max())]]
        counts.append(f'{name}: {len(right)} of {len(mine)}')
    lines.append(['target', '3 frames at 100 Hz + h = 20 ms', TARGET_MS, TARGET_MS])
    table = _common.markdown(['--stale-frames', '', 'median [ms]', 'worst [ms]'], lines)
    return (f'Dropouts of 1 s in driven emulated sessions, one session per setting; stopped '
            f'first on pose_stale naming the robot that was lost (only those are in the '
            f'table): {"; ".join(counts)}. The fault starts at the capture of the first '
            f'missed frame; the emulated motion capture adds its latency (20 ms) before any '
            f'detector can see it. Machine: 2 cores.\n\n{table}')


def main() -> int:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    settings = [int(k) for k in sys.argv[2:]] or list(SETTINGS)
    rows = []
    for k in settings:
        with tempfile.TemporaryDirectory() as tmp:
            rows += measure(rounds, Path(tmp) / 'estop', k)
    _common.save(NAME, rows, tables(rows), ' '.join(['.venv/bin/python', *sys.argv]))
    return 0


if __name__ == '__main__':
    _common.main_or_tables(NAME, tables, main)

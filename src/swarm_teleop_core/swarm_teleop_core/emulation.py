"""Emulated hardware for the robot path (``robot_emulator``): differential-drive robots as a
Jazzy diff_drive_controller drives them, and a motion-capture system that sees them.

Neither is the law's model: the robots have wheel speed and acceleration limits, a first-order
wheel response and stop by themselves ``cmd_timeout`` after the last command; the motion
capture adds noise, a latency and dropouts. The control path sees only the motion capture.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class DiffDriveParams:
    """A TurtleBot3 Burger's figures by default."""

    wheel_radius: float = 0.033  # [m]
    wheel_separation: float = 0.160  # [m]
    wheel_speed_max: float = 6.67  # [rad/s] (0.22 m/s)
    wheel_accel_max: float = 40.0  # [rad/s^2]
    time_constant: float = 0.05  # [s] first-order wheel response
    cmd_timeout: float = 0.5  # [s] diff_drive_controller's cmd_vel_timeout


class DiffDriveFleet:
    """N differential-drive robots: pose (x, y, th), wheel speeds (left, right)."""

    def __init__(self, centres: np.ndarray, headings: np.ndarray,
                 params: DiffDriveParams = DiffDriveParams()) -> None:
        self.p = params
        self.xy = np.array(centres, dtype=float).reshape(-1, 2)
        self.th = np.array(headings, dtype=float).reshape(-1)
        n = len(self.th)
        self.wheels = np.zeros((n, 2))
        self.target = np.zeros((n, 2))  # commanded (v, w)
        self.last_command = np.full(n, -np.inf)
        self.stuck = np.zeros(n, dtype=bool)  # fault injection: the left wheel does not turn

    def command(self, i: int, v: float, w: float, t: float) -> None:
        """A cmd_vel of robot i at wall time t [s]."""
        self.target[i] = (v, w)
        self.last_command[i] = t

    def body_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(v, w) from the wheel speeds."""
        r, b = self.p.wheel_radius, self.p.wheel_separation
        return r * self.wheels.sum(axis=1) / 2.0, r * (self.wheels[:, 1] - self.wheels[:, 0]) / b

    def step(self, dt: float, t: float) -> None:
        """Advance ``dt`` [s] at wall time t: stale commands become a stop, the wheels move
        toward the command (clipped speed, limited acceleration, first order), the pose
        follows the unicycle kinematics (midpoint heading)."""
        p = self.p
        target = np.where((t - self.last_command > p.cmd_timeout)[:, None], 0.0, self.target)
        half = target[:, 1] * p.wheel_separation / 2.0
        wanted = np.stack([target[:, 0] - half, target[:, 0] + half], axis=1) / p.wheel_radius
        wanted = np.clip(wanted, -p.wheel_speed_max, p.wheel_speed_max)
        change = (wanted - self.wheels) * min(1.0, dt / p.time_constant)
        limit = p.wheel_accel_max * dt
        self.wheels += np.clip(change, -limit, limit)
        self.wheels[self.stuck, 0] = 0.0
        v, w = self.body_velocity()
        mid = self.th + 0.5 * w * dt
        self.xy += (v * dt)[:, None] * np.stack([np.cos(mid), np.sin(mid)], axis=1)
        self.th = np.arctan2(np.sin(self.th + w * dt), np.cos(self.th + w * dt))


@dataclass(frozen=True)
class MocapParams:
    """Realistic by default (an optical system over Wi-Fi-free Ethernet, receipt-stamped)."""

    noise_position: float = 0.001  # [m] standard deviation per axis
    noise_heading: float = 0.005  # [rad]
    latency: float = 0.02  # [s] from the robot's pose to its publication
    dropout: float = 0.02  # probability that a frame of a body is lost


class MocapChannel:
    """Frames in at the capture rate; each body's pose out ``latency`` later, noisy, or lost."""

    def __init__(self, n: int, params: MocapParams = MocapParams(), seed: int = 0) -> None:
        self.p, self.n = params, n
        self.rng = np.random.default_rng(seed)
        self.queue: deque = deque()
        self.lost = 0
        self.frames = 0

    def capture(self, t: float, xy: np.ndarray, th: np.ndarray,
                faults: Callable[[np.ndarray, np.ndarray, np.ndarray],
                                 tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
                ) -> None:
        """A frame of every body's true pose at wall time t [s] (``faults``: what an injected
        fault makes of the frame: seen, xy, th -> the same)."""
        p = self.p
        seen = self.rng.random(self.n) >= p.dropout
        self.lost += int((~seen).sum())
        self.frames += self.n
        noisy_xy = xy + self.rng.normal(0.0, p.noise_position, xy.shape)
        noisy_th = th + self.rng.normal(0.0, p.noise_heading, th.shape)
        if faults is not None:
            seen, noisy_xy, noisy_th = faults(seen, noisy_xy, noisy_th)
        self.queue.append((t + p.latency, seen, noisy_xy, noisy_th))

    def due(self, t: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The frames whose latency has passed at t: (seen mask, xy, heading) each."""
        out = []
        while self.queue and self.queue[0][0] <= t + 1e-9:
            _, seen, xy, th = self.queue.popleft()
            out.append((seen, xy, th))
        return out


def yaw_quaternion(th: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by th about z (REP 103: z up, counter-clockwise)."""
    return 0.0, 0.0, float(np.sin(th / 2.0)), float(np.cos(th / 2.0))


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """The heading (rotation about z) of a unit quaternion."""
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


FAULT_KINDS = ('dropout', 'frozen', 'nan', 'stuck_wheel')


@dataclass(frozen=True)
class HardwareFault:
    """A fault of one robot's emulated hardware over a window of the run clock: its
    motion-capture body lost (``dropout``), its pose frozen where the window began
    (``frozen``) or not a number (``nan``), or its left wheel stuck (``stuck_wheel``: the robot
    no longer does what it is commanded)."""

    robot: int  # 0-based
    kind: str
    start: float  # [s] on the run clock
    duration: float  # [s] (inf: to the end)

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


def parse_faults(text: str, n: int) -> tuple[HardwareFault, ...]:
    """``"K:kind:start:duration;..."`` (K the 1-based slave id, times in seconds of the run
    clock, ``inf`` allowed as the duration); ValueError names the entry and what is wrong."""
    faults = []
    for entry in (e.strip() for e in str(text).split(';')):
        if not entry:
            continue
        parts = entry.split(':')
        if len(parts) != 4:
            raise ValueError(f'{entry!r}: a fault is "K:kind:start:duration"')
        robot, kind, start, duration = parts
        if not robot.strip().isdigit() or not 1 <= int(robot) <= n:
            raise ValueError(f'{entry!r}: robot {robot!r} is not a slave id in 1..{n}')
        if kind not in FAULT_KINDS:
            raise ValueError(f'{entry!r}: kind must be one of {", ".join(FAULT_KINDS)}')
        try:
            t0, length = float(start), float(duration)
        except ValueError:
            raise ValueError(f'{entry!r}: start and duration must be numbers [s]') from None
        if not (np.isfinite(t0) and length > 0):
            raise ValueError(f'{entry!r}: start must be finite and duration positive')
        faults.append(HardwareFault(int(robot) - 1, kind, t0, length))
    return tuple(faults)


class FaultInjector:
    """Applies ``HardwareFault``s to the fleet and to each motion-capture frame."""

    def __init__(self, faults: tuple[HardwareFault, ...], n: int) -> None:
        self.faults, self.n = faults, n
        self.frozen: dict[int, tuple[np.ndarray, float]] = {}  # fault index -> pose held

    def stuck(self, t: float) -> np.ndarray:
        """Which robots have a stuck wheel at run time t."""
        out = np.zeros(self.n, dtype=bool)
        for f in self.faults:
            if f.kind == 'stuck_wheel' and f.active(t):
                out[f.robot] = True
        return out

    def frame(self, t: float, seen: np.ndarray, xy: np.ndarray, th: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One frame (bodies seen, positions, headings) as the faulty system reports it."""
        seen, xy, th = seen.copy(), xy.copy(), th.copy()
        for k, f in enumerate(self.faults):
            if not f.active(t):
                self.frozen.pop(k, None)
                continue
            if f.kind == 'dropout':
                seen[f.robot] = False
            elif f.kind == 'nan':
                xy[f.robot] = np.nan
            elif f.kind == 'frozen':
                held = self.frozen.setdefault(k, (xy[f.robot].copy(), float(th[f.robot])))
                xy[f.robot], th[f.robot] = held
        return seen, xy, th

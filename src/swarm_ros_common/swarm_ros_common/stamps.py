"""Time stamps and vectors between ROS messages and the core's numbers (no node needed)."""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time
import numpy as np


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_ns(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds (rounded)."""
    return int(round(seconds * 1e9))


def vector(msg: Any, dim: int) -> np.ndarray:
    """First ``dim`` components of a geometry_msgs Vector3 or Point."""
    return np.array([msg.x, msg.y, msg.z][:dim], dtype=float)


def fill_xyz(target: Any, values: np.ndarray) -> None:
    """Write up to three components into a Vector3 or Point (missing ones are zero)."""
    padded = np.zeros(3)
    padded[:len(values)] = values
    target.x, target.y, target.z = (float(v) for v in padded)

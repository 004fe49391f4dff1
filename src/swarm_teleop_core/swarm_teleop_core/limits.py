"""The designed swarm's speeds against the robots' limits (unicycles).

A unicycle at its look-ahead point moves at h' = v e + d w n, so |h'| <= min(v_max, d w_max)
keeps both |v| <= v_max and |w| <= w_max whatever its heading: that is the speed its
look-ahead point may reach without the dynamic extension being cut (a cut command voids the
guarantee). The check runs the design's sampled loop (its period and delays) under the
scenario's first push at f_bar from rest, as the follow-speed figure does, and compares each
slave's peak look-ahead speed with its limit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .controllers import swarm_controller
from .design import Design
from .following import FOLLOW_PUSH_TIME, push_direction_of
from .scenario import Scenario
from .simulate import simulate


def speed_limits(scenario: Scenario) -> np.ndarray:
    """Per slave: the look-ahead speed within every limit, min(v_max, d w_max) (inf for a
    slave without limits)."""
    return np.array([m.speed_limit for m in scenario.slave_models], dtype=float)


def check_speed_limits(scenario: Scenario, design: Design,
                       push_time: float = FOLLOW_PUSH_TIME) -> dict[str, Any] | None:
    """Peak speeds of the design's push run against ``speed_limits`` (None when no slave
    has limits): ``peak_speed``, ``limit``, ``within`` per slave and ``ok``."""
    limits = speed_limits(scenario)
    if not np.isfinite(limits).any():
        return None
    push = scenario.f_bar * push_direction_of(scenario)
    controller = swarm_controller('tree_connectivity', design, scenario.tree,
                                  scenario.positions)
    run = simulate(scenario, controller, period=design.period or scenario.period,
                   duration=push_time, profile=lambda t: push,
                   stop_distance=scenario.radius, relay_delay=design.relay_delay_steps,
                   compute_delay=design.compute_delay_steps)
    peak = np.linalg.norm(run.v, axis=-1).max(axis=0)
    within = peak <= limits
    return {'peak_speed': peak.tolist(), 'limit': limits.tolist(),
            'within': within.tolist(), 'ok': bool(within.all()), 'push_time': push_time}

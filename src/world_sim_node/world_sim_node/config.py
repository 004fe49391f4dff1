"""world_sim's parameters: declared (typed, described) and validated in one place."""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node
from swarm_ros_common import declare
from swarm_teleop_core import topics
from swarm_teleop_core.el_plant import PHYSICS as BACKENDS
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.scenario import Scenario
from swarm_teleop_core.world.pacer import OVERLOAD_POLICIES
from swarm_teleop_core.world.relays import LinkFaults, parse_link_faults

PHYSICS = tuple(BACKENDS)  # el_plant.PHYSICS: the backends by name


@dataclass(frozen=True)
class WorldConfig:
    mode: str
    physics: str
    step_timeout: float
    startup_timeout: float
    min_subscribers: int
    wait_for_start: bool
    absent_after: int
    force_timeout: float
    silent_after: float
    expect_operator: bool
    max_control_force: float
    duration: float
    exit_at_end: bool
    linger: float
    ack_timeout: float
    marker_every: int
    republish_period: float
    real_time_factor: float
    monitor_every: int
    on_overload: str
    link_faults: LinkFaults
    fault_seed: int


def declare_world_config(node: Node, s: Scenario) -> WorldConfig:
    """Declare every world_sim parameter on ``node`` and return their checked values."""
    mode = declare(node, 'clock_mode', 'lockstep', 'lockstep | realtime')
    physics = declare(node, 'physics', 'mujoco', 'Physics backend: mujoco | point_mass')
    values = dict(
        mode=mode, physics=physics,
        step_timeout=declare(node, 'step_timeout', 2.0,
                             'lockstep: wall seconds to wait for all forces of a step'),
        startup_timeout=declare(node, 'startup_timeout', 60.0,
                                'Wall seconds to wait at step 0 for the subscribers and, in '
                                'lockstep, every participant'),
        min_subscribers=declare(node, 'min_subscribers', 1,
                                'Step 0 waits until every state topic has this many '
                                'subscribers (2 with a recorder)'),
        wait_for_start=declare(node, 'wait_for_start_signal', False,
                               f'Step 0 also waits for {topics.WORLD_START} (sent by a '
                               'recorder once it hears every topic)'),
        absent_after=declare(node, 'absent_after_missed', 5,
                             'lockstep: consecutive missed steps after which a sender is not '
                             'waited for until it publishes again'),
        force_timeout=declare(node, 'force_timeout', 0.1,
                              'realtime: forces older than this many sim seconds are not '
                              'applied'),
        silent_after=declare(node, 'silent_after', 0.5,
                             'realtime: a slave that published once and then not for this '
                             'many wall seconds is absent (its pose is no longer relayed) '
                             'until it publishes again'),
        expect_operator=declare(node, 'expect_operator', True,
                                'lockstep: also wait for the operator force of a step'),
        max_control_force=declare(node, 'max_control_force', 1.0e4,
                                  'Bound on |u_i| where slave forces enter the world [N]'),
        duration=declare(node, 'duration', float(s.duration),
                         'Sim time at which stepping stops (<= 0: never)'),
        exit_at_end=declare(node, 'exit_at_end', False,
                            'Exit with code 0 once duration is reached'),
        linger=declare(node, 'linger', 0.5,
                       'Wall seconds to keep running after the end before exiting'),
        ack_timeout=declare(node, 'ack_timeout', 10.0,
                            'Wall seconds to wait at exit for subscribers to acknowledge every '
                            'published message'),
        marker_every=declare(node, 'marker_every', 5, 'Steps between marker updates'),
        republish_period=declare(node, 'republish_period', 0.2,
                                 'lockstep: wall seconds between re-sends of the current step '
                                 'while waiting (late joiners)'),
        real_time_factor=declare(node, 'real_time_factor', 1.0,
                                 'realtime: sim seconds per wall second'),
        monitor_every=declare(node, 'monitor_every', 1,
                              'Publish /world/status every this many steps (states, relays, '
                              '/clock and /world/links: every step)'),
        on_overload=declare(node, 'on_overload', 'slow',
                            'realtime, when forces come later than a period: slow (lower the '
                            'real-time factor until they are in time) | stop (exit 1) | warn'))
    drop = declare(node, 'relay_drop_probability', 0.0,
                   'Fault injection: probability that a relayed pose is dropped')
    delay = declare(node, 'relay_delay_steps', 0,
                    'Fault injection: relayed poses arrive this many control periods late')
    spec = declare(node, 'link_faults', '',
                   'Per-link faults "i-j:drop:delay;..." (override the globals)')
    seed = declare(node, 'fault_seed', 0, 'Seed of the relay-drop draws')
    if mode not in topics.CLOCK_MODES:
        raise SwarmTeleopError(f'parameter clock_mode: must be one of '
                               f'{", ".join(topics.CLOCK_MODES)}, got {mode!r}')
    if values['monitor_every'] < 1:
        raise SwarmTeleopError(f'parameter monitor_every: must be >= 1, got '
                               f'{values["monitor_every"]}')
    if values['on_overload'] not in OVERLOAD_POLICIES:
        raise SwarmTeleopError(f'parameter on_overload: must be one of '
                               f'{", ".join(OVERLOAD_POLICIES)}, got {values["on_overload"]!r}')
    if not values['real_time_factor'] > 0:
        raise SwarmTeleopError(f'parameter real_time_factor: must be positive, got '
                               f'{values["real_time_factor"]:g}')
    if physics not in PHYSICS:
        raise SwarmTeleopError(f'parameter physics: must be one of {", ".join(PHYSICS)}, '
                               f'got {physics!r}')
    return WorldConfig(**values, link_faults=parse_link_faults(s.tree, drop, delay, spec),
                       fault_seed=seed)

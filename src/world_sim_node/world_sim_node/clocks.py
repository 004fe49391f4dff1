"""How world_sim advances time: lockstep (event-driven, with a watchdog) or realtime (a timer).

Both drive the node through the same few calls (``try_start``, ``try_advance``, ``advance``,
``publish_step``, ``mark_absent``); the rules themselves are in ``StepBarrier``.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
from rclpy.clock import Clock, ClockType
from swarm_ros_common import request_exit, to_ns
from swarm_teleop_core.world.barrier import Action, StepBarrier
from swarm_teleop_core.world.pacer import OverloadPacer, PaceChange

if TYPE_CHECKING:
    from .world_sim import WorldSim

STEADY = Clock(clock_type=ClockType.STEADY_TIME)


class LockstepClock:
    """Step when every expected input of the current step is in (event-driven); a watchdog
    times steps out and re-sends the current one while waiting."""

    announce_drops = True
    defer_monitoring = False  # the world waits for the forces anyway

    def __init__(self, world: 'WorldSim') -> None:
        self.world = world
        timeout = world.config.step_timeout
        world.create_timer(max(0.005, min(0.05, timeout / 10)), self._watchdog, clock=STEADY)

    def on_input(self) -> None:
        self.world.try_advance()

    def on_start_signal(self) -> None:
        if not self.world.started:
            self.world.try_start()

    def fresh(self, stamps: np.ndarray, t: int) -> np.ndarray:
        return stamps == t

    def _watchdog(self) -> None:
        w = self.world
        if w.finished:
            return
        if not w.started:
            w.try_start()
            return
        now = time.monotonic()
        timeout = w.config.startup_timeout if w.k == 0 else w.config.step_timeout
        action = StepBarrier.action(now - w.step_started, timeout, now - w.last_publish,
                                    w.config.republish_period)
        if action is Action.ADVANCE:
            missing = w.barrier.waiting_for(w.t_ns, w.inbox.stamps)
            for sender in missing:
                w.get_logger().warning(
                    f'step {w.k} (t = {w.t_ns / 1e9:.3f} s): no input from '
                    f'{w.sender_name(sender)} within {timeout:g} s; stepping without it')
            for sender in w.barrier.timed_out(missing):
                w.mark_absent(sender, f'silent for {w.config.absent_after} steps; no longer '
                              'waiting for it')
            w.advance()
        elif action is Action.RESEND:
            w.publish_step(new_step=False)


class RealtimeClock:
    """Step on a wall-clock timer (period / real-time factor) with the newest fresh forces;
    the ``OverloadPacer`` watches how late the forces are and applies ``on_overload``."""

    announce_drops = False
    # the monitoring topics go out after the forces: they must not delay the control loop
    defer_monitoring = True

    def __init__(self, world: 'WorldSim') -> None:
        self.world = world
        c = world.config
        self.pacer = OverloadPacer(c.on_overload, c.real_time_factor,
                                   covered_delay=world.design_compute_delay)
        self.timer = world.create_timer(world.scenario.period / self.pacer.factor, self._tick,
                                        clock=STEADY)
        self.retired: list = []
        self.last_tick = 0  # wall ns of the previous tick
        self.held = 0  # ticks the world held its step for a force later than covered

    def on_input(self) -> None:
        pass

    def on_start_signal(self) -> None:
        pass

    def fresh(self, stamps: np.ndarray, t: int) -> np.ndarray:
        return stamps >= t - to_ns(self.world.config.force_timeout)

    def _tick(self) -> None:
        w = self.world
        while self.retired and self.retired[0] is not self.timer:
            w.destroy_timer(self.retired.pop(0))
        if not w.started:
            w.try_start()
        elif not w.finished:
            now = time.monotonic_ns()
            for i in w.barrier.silent(now, to_ns(w.config.silent_after)):
                w.mark_absent(i, f'no force for {w.config.silent_after:g} s (wall clock)')
            # only answers that came in this period can be late ones: a slave that sent none
            # is silent (dead or stuck), and the silence rule, not the pacer, deals with it
            live = w.barrier.answering(self.last_tick)
            self.last_tick = now
            stamps = w.inbox.stamps[:w.n]
            lateness = OverloadPacer.lateness(stamps, live, w.t_ns, w.h_ns)
            latest = OverloadPacer.latest(stamps, live) if lateness else None
            change = self.pacer.observe(w.k, lateness, None if latest is None else
                                        w.sender_name(latest))
            if change is not None:
                self._apply(change)
                if change.action == 'stop':
                    return
            if self.pacer.holds(lateness):  # a force later than the design covers: wait
                self.held += 1
                w.get_logger().warning(
                    f'step {w.k} (t = {w.t_ns / 1e9:.3f} s) held for a force {lateness} '
                    f'periods late (the design covers {self.pacer.covered_delay}; '
                    f'{self.held} ticks held so far)', throttle_duration_sec=5.0)
                return
            w.advance()

    def _apply(self, change: PaceChange) -> None:
        w = self.world
        at = f't = {w.t_ns / 1e9:.3f} s'
        if change.action == 'stop':
            w.get_logger().error(f'{at}: overloaded ({change.reason}); stopping '
                                 '(on_overload stop)')
            w.finished = True
            request_exit(w, 1, f'overloaded at {at}: {change.reason} (on_overload stop)')
        elif change.action == 'warn':
            w.get_logger().warning(f'{at}: overloaded ({change.reason}); links may break '
                                   '(on_overload warn)')
        else:
            w.get_logger().warning(f'{at}: real-time factor {change.factor:.3g} '
                                   f'({"slowed: " if change.action == "slow" else "back up: "}'
                                   f'{change.reason})')
            # a timer must not be destroyed inside its own callback: the old one is
            # cancelled now and destroyed at the first tick of the new one
            self.timer.cancel()
            self.retired.append(self.timer)
            self.timer = w.create_timer(w.scenario.period / change.factor, self._tick,
                                        clock=STEADY)
        w.publish_status()  # every change reaches the record, whatever the decimation


CLOCKS = {'lockstep': LockstepClock, 'realtime': RealtimeClock}

"""Realtime overload policy: what the world does when the slaves' forces come late.

In realtime the world applies, at the tick that ends step k, the newest force each slave has
sent. An answer is *on time* when it is the force of step k itself (computed from the state
the world published at the start of the step, as in lockstep); it is *late* by ``a`` periods
when the newest force is that of step k - a. The design covers ``compute_delay`` late periods
(realtime runs are designed for one); lateness beyond that is outside what Theorem 1's gains
were checked for, and a link may break.

Policies (``on_overload``):
- ``slow``: lower the world's real-time factor while answers are late, raise it back once they
  have been in time for a window, as fast as it was lowered; every change is a logged event.
  And the world never applies an answering slave's force later than the design covers: it
  holds the step (sim time waits a tick, ``holds``) until that force comes, so what the
  validation covers (forces at most ``covered_delay`` late: ``validation.Lateness``) is all
  the world applies, also in the periods after a change, when the pacer judges again only
  after ``settle`` steps;
- ``stop``: end the run with the reason at the first overloaded window;
- ``warn``: log it and go on (links may break).

Only slaves that are answering count: one that has gone silent (a dead process, a robot out
of the network) is not late but absent, and the world decides that on the wall clock
(``StepBarrier.answering`` / ``silent``); slowing the world for it would only freeze the
operator's session.

No ROS, no clock: the world reports each step's lateness and applies the decisions.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

OVERLOAD_POLICIES = ('slow', 'stop', 'warn')
WINDOW = 25  # steps the pacer judges together
LATE_FRACTION = 0.1  # a window is overloaded with more than this share of late steps


def admitted_late_steps(window: int = WINDOW, late_fraction: float = LATE_FRACTION) -> int:
    """The most late steps a window may hold without the pacer acting (``observe``: a window
    is overloaded when its late steps exceed ``late_fraction`` x ``window``)."""
    return int(late_fraction * window + 1e-9)


def longest_admitted_run(window: int = WINDOW, late_fraction: float = LATE_FRACTION) -> int:
    """The longest run of late steps (each within the design) before the pacer has acted
    twice: ``admitted_late_steps`` + 1 trigger it, then it judges again only after a window."""
    return admitted_late_steps(window, late_fraction) + 1 + window


@dataclass(frozen=True)
class PaceChange:
    """A decision: ``factor`` is the new real-time factor (``stop``: the run ends)."""

    step: int
    factor: float
    action: str  # 'slow', 'recover', 'stop', 'warn'
    reason: str


class OverloadPacer:
    """Watches per-step lateness and decides real-time factor changes.

    A window of ``window`` steps is *overloaded* when more than ``late_fraction`` of its steps
    had a late answer, or when any answer was later than ``covered_delay`` periods (beyond
    the design). ``slow`` then multiplies the factor by ``slow_by`` (not below
    ``min_factor``); after ``recover_after`` steps without a late answer it divides it by
    ``recover_by`` (not above the nominal factor). By default recovery mirrors slowing: the
    same factor, once per window of on-time steps.

    Hysteresis: a recovery that is overloaded again within two windows doubles the on-time
    run the next recovery waits for (up to ``max_backoff`` times ``recover_after``); a
    recovery that holds for two windows resets it. So a load the nominal factor cannot carry
    does not settle into a cycle of a late window and an on-time window: the late steps
    become rarer at every failed recovery.
    """

    def __init__(self, policy: str, nominal_factor: float, covered_delay: int = 1,
                 window: int = WINDOW, late_fraction: float = LATE_FRACTION, slow_by: float = 0.7,
                 recover_by: float = 0.7, recover_after: int = 25,
                 min_factor: float = 0.02, max_backoff: int = 64) -> None:
        if policy not in OVERLOAD_POLICIES:
            raise ValueError(f'on_overload: must be one of {", ".join(OVERLOAD_POLICIES)}, '
                             f'got {policy!r}')
        if not nominal_factor > 0:
            raise ValueError(f'real_time_factor: must be positive, got {nominal_factor:g}')
        self.policy = policy
        self.nominal = self.factor = float(nominal_factor)
        self.covered_delay = covered_delay
        self.window = window
        self.late_fraction = late_fraction
        self.slow_by, self.recover_by = slow_by, recover_by
        self.recover_after = recover_after
        self.recover_wait = recover_after  # grows after failed recoveries (hysteresis)
        self.max_wait = recover_after * max_backoff
        self.last_recover: int | None = None  # step of the last recovery still on probation
        self.min_factor = min(min_factor, nominal_factor)
        self.recent: deque[bool] = deque(maxlen=window)
        self.on_time_run = 0
        self.settle = 5
        self.since_change = window  # the first overload is acted on at once
        self.late_steps = 0
        self.worst_lateness = 0
        self.changes: list[PaceChange] = []
        self.stopped = False

    def holds(self, lateness: int) -> bool:
        """Whether the world holds this step rather than apply a force ``lateness`` periods
        late (``slow`` only: ``warn`` goes on and may lose links, ``stop`` ends the run)."""
        return self.policy == 'slow' and not self.stopped and lateness > self.covered_delay

    @staticmethod
    def lateness(stamps: np.ndarray, live: np.ndarray, t_ns: int, h_ns: int) -> int:
        """Periods by which the most late live slave's newest force trails step ``t_ns``
        (0: every answer on time). Slaves that have not answered yet are left out: one that
        stays silent is marked absent by the world, not slowed down for."""
        answered = stamps[live & (stamps >= 0)]
        if answered.size == 0:
            return 0
        return int(max(0, -(-int(t_ns - answered.min()) // h_ns)))

    @staticmethod
    def latest(stamps: np.ndarray, live: np.ndarray) -> int | None:
        """Index of the live slave whose newest force is the oldest (None: no live answer)."""
        answered = np.flatnonzero(live & (stamps >= 0))
        return int(answered[np.argmin(stamps[answered])]) if answered.size else None

    def observe(self, step: int, lateness: int, who: str | None = None) -> PaceChange | None:
        """Record the lateness at the end of ``step`` (``who``: the latest sender, named in
        the reason of a decision); a decision when one is due."""
        late = lateness > 0
        self.recent.append(late)
        self.late_steps += late
        self.worst_lateness = max(self.worst_lateness, lateness)
        self.on_time_run = 0 if late else self.on_time_run + 1
        self.since_change += 1
        if self.stopped:
            return None
        if self.last_recover is not None and step - self.last_recover > 2 * self.window:
            self.last_recover, self.recover_wait = None, self.recover_after  # it held
        beyond = lateness > self.covered_delay
        overloaded = beyond or (len(self.recent) == self.window and
                                sum(self.recent) > self.late_fraction * self.window)
        # after a change, give the answers a few periods (beyond the design) or a window to
        # catch up before judging again
        if overloaded and self.since_change >= (self.settle if beyond else self.window):
            from_whom = f' from {who}' if who else ''
            why = (f'a force {lateness} periods late{from_whom} (the design covers '
                   f'{self.covered_delay})' if beyond else
                   f'{sum(self.recent)} of the last {self.window} steps had a late force'
                   + (f' (the latest{from_whom})' if who else ''))
            return self._decide(step, why)
        if self.policy == 'slow' and self.factor < self.nominal and \
                self.on_time_run >= self.recover_wait and self.since_change >= self.window:
            return self._change(step, min(self.nominal, self.factor / self.recover_by),
                                'recover', f'{self.on_time_run} steps with every force in time')
        return None

    def _decide(self, step: int, why: str) -> PaceChange | None:
        if self.policy == 'stop':
            self.stopped = True
            return self._change(step, self.factor, 'stop', why)
        if self.policy == 'warn':
            self.since_change = 0
            self.recent.clear()
            change = PaceChange(step, self.factor, 'warn', why)
            self.changes.append(change)
            return change
        if self.factor <= self.min_factor:
            return None
        if self.last_recover is not None:  # the last recovery did not hold: wait longer
            self.recover_wait = min(self.max_wait, 2 * self.recover_wait)
            self.last_recover = None
        return self._change(step, max(self.min_factor, self.factor * self.slow_by), 'slow', why)

    def _change(self, step: int, factor: float, action: str, reason: str) -> PaceChange:
        self.factor = factor
        self.since_change = 0
        self.recent.clear()
        change = PaceChange(step, factor, action, reason)
        self.changes.append(change)
        if action == 'recover':
            self.last_recover = step
        return change

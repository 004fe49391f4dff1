"""Which inputs a step waits for, and who is absent: the lockstep barrier and silence rules.

Senders are the N slaves (0..N-1) and the operator (``operator`` = N). A sender is *absent*
after ``absent_after`` consecutive missed steps (lockstep), after ``silent_after`` wall
seconds of silence (realtime: counted on the wall clock, so a world slowed down by overload
does not take longer to notice a dead robot), or at once when the runner reports its process
dead; an absent sender is not waited for, its force is zero and, for a slave that had
published, its pose is no longer relayed, until it publishes again.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum

import numpy as np


class Action(enum.Enum):
    """What the lockstep world does at a watchdog tick."""

    WAIT = 'wait'
    ADVANCE = 'advance'  # step now (every input came, or the step timed out)
    RESEND = 'resend'  # publish the current step again (late joiners, stuck slaves)


@dataclass
class StepBarrier:
    """Counts and absences of the N slaves and the operator."""

    n_slaves: int
    absent_after: int = 5
    expect_operator: bool = True

    def __post_init__(self) -> None:
        self.operator = self.n_slaves
        self.absent = np.zeros(self.n_slaves + 1, dtype=bool)
        self.consecutive_missed = np.zeros(self.n_slaves + 1, dtype=int)
        self.missed_by_slave = np.zeros(self.n_slaves, dtype=int)
        self.missed_steps = 0
        self.last_heard = np.full(self.n_slaves + 1, -1, dtype=np.int64)  # wall ns

    def waiting_for(self, t: int, stamps: np.ndarray) -> list[int]:
        """Senders whose input stamped t is missing (absent ones are not waited for)."""
        missing = (stamps != t) & ~self.absent
        if not self.expect_operator:
            missing[self.operator] = False
        return np.flatnonzero(missing).tolist()

    def complete(self, t: int, stamps: np.ndarray) -> bool:
        """Whether no input stamped t is missing (``waiting_for`` is empty); one vectorised
        check, made at every input."""
        missing = (stamps != t) & ~self.absent
        return not (missing[:self.n_slaves].any() or
                    (self.expect_operator and missing[self.operator]))

    def slaves_answered(self, t: int, stamps: np.ndarray) -> bool:
        """Realtime: whether every slave not absent has a force stamped t or later (the
        operator is not counted: its force is not an answer to a state)."""
        slaves = stamps[:self.n_slaves]
        return not ((slaves < t) & ~self.absent[:self.n_slaves]).any()

    def arrived(self, sender: int) -> bool:
        """A sender's input arrived; True when it was absent until now."""
        was_absent = bool(self.absent[sender])
        self.absent[sender] = False
        self.consecutive_missed[sender] = 0
        return was_absent

    def heard(self, sender: int, wall_ns: int) -> None:
        """A valid input of ``sender`` arrived at wall time ``wall_ns`` (monotonic)."""
        self.last_heard[sender] = wall_ns

    def answering(self, since_ns: int) -> np.ndarray:
        """Realtime: slaves not absent that were heard from at or after wall time
        ``since_ns`` (the previous tick). Only an answer that came in this period can be a
        late one; a slave that sent nothing is silent (dead, stuck, cut off), not late, and
        its stale stamp must not be counted as overload (``OverloadPacer.lateness``): the
        silence rule deals with it."""
        heard = self.last_heard[:self.n_slaves]
        return ~self.absent[:self.n_slaves] & (heard >= 0) & (heard >= since_ns)

    def timed_out(self, missing: list[int]) -> list[int]:
        """The step goes on without ``missing``: count it; returns the newly absent senders."""
        newly_absent = []
        for sender in missing:
            self.consecutive_missed[sender] += 1
            if sender < self.n_slaves:
                self.missed_by_slave[sender] += 1
            if self.consecutive_missed[sender] >= self.absent_after:
                newly_absent.append(sender)
        self.missed_steps += 1
        return newly_absent

    def silent(self, wall_ns: int, silent_after_ns: int) -> list[int]:
        """Realtime: slaves not absent that published once and then not for
        ``silent_after_ns`` wall nanoseconds."""
        heard = self.last_heard[:self.n_slaves]
        return [int(i) for i in np.flatnonzero((heard >= 0) & (heard < wall_ns - silent_after_ns)
                                               & ~self.absent[:self.n_slaves])]

    def gone(self, stamps: np.ndarray) -> np.ndarray:
        """Slaves taken for dead: absent after having published (they transmit nothing)."""
        return self.absent[:self.n_slaves] & (stamps[:self.n_slaves] >= 0)

    @staticmethod
    def action(waited: float, timeout: float, since_publish: float,
               republish_period: float) -> Action:
        """Lockstep watchdog decision from wall-clock intervals [s]: time out the step, or
        re-send it early enough that a slave waiting for a relay that will not come answers
        before the step times out."""
        if waited > timeout:
            return Action.ADVANCE
        if since_publish > min(republish_period, timeout / 2):
            return Action.RESEND
        return Action.WAIT

"""The swarm's safety layer: one latched e-stop, raised by watchdog rules over what the swarm
already knows (its tree, the radius r, every link's margin, every slave's pose and command).

Theorem 1 guarantees the tree for the *continuous-time law on the paper's model*; a robot lab
also has lost poses, dead processes and robots that do not obey. The rules here turn each of
those into a reason to stop, and nothing but an explicit resume clears a stop:

- a slave's pose is stale (no fresh frame for ``pose_timeout`` seconds, and another slave
  sent ``pose_frames`` states of its own since then: a stall of the whole machine delays
  every stream alike and trips nothing) or not finite;
- a tree link's margin r - |x_i - x_j| falls below ``margin_stop`` (a fraction of r), or the
  link reaches r; below ``margin_warn`` the operator force is scaled down linearly, to 0 at
  ``margin_stop`` (any scale in [0, 1] keeps |f| <= f_bar, so Assumption 2 still holds);
- a slave's commands stop (no force for ``command_timeout`` seconds) or its process ends;
- a robot's tracking error exceeds its allowance (``tracking_error`` [m], holonomic
  reference models: the design's e_max);
- the plant (world or robot bridges) goes silent for ``plant_timeout`` wall seconds, counted
  up to the previous check: what came while the checker itself stalled is still queued
  behind its timer, so its own stall is never the plant's silence.

Times are in seconds. The control rules (poses, commands) run on the time base the caller
chooses: sim time for a simulated plant (so a loaded machine that slows a lockstep world does
not look like a fault), the wall clock for robots; the plant's silence is always counted on
the wall clock (a dead world stops sim time too). The monitor is pure: the
``safety_watchdog`` node feeds it and publishes its state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import SwarmTeleopError


@dataclass(frozen=True)
class SafetyLimits:
    """The watchdog's thresholds (the defaults suit motion capture at 100 Hz and h = 20 ms)."""

    pose_timeout: float = 0.05  # s without a fresh pose of a slave: 5 frames at 100 Hz
    # and only once another slave's states have moved on by this many of its own (received
    # by the watchdog): after a stall that delayed or thinned every state alike, the first
    # state to arrive moves the newest stamp by the whole stall, but each stream by one
    pose_frames: int = 3
    # s after the first pose of any slave that the others' first poses may take (each bridge
    # or driver finds its pose source on its own at start-up)
    pose_startup: float = 1.0
    margin_warn: float = 0.10  # fraction of r: below it the operator force is scaled down
    margin_stop: float = 0.03  # fraction of r: below it, e-stop
    command_timeout: float = 0.25  # s without a force from a slave that has commanded
    plant_timeout: float = 0.25  # s without any state from the plant once it has started
    tracking_error: float = float('inf')  # m: a robot's allowed distance to its reference
    # a slave whose process ended stops the swarm; False (``--tolerate-slave-death``): the
    # swarm goes on without it, and its silence is no reason to stop
    stop_on_slave_death: bool = True

    def check(self) -> list[str]:
        """The problems with these limits, as 'field: reason' (empty when they are fine)."""
        problems = []
        for name in ('pose_timeout', 'pose_startup', 'command_timeout', 'plant_timeout',
                     'tracking_error'):
            value = getattr(self, name)
            if not value > 0:
                problems.append(f'{name}: must be positive, got {value!r}')
        if not (isinstance(self.pose_frames, int) and self.pose_frames >= 1):
            problems.append(f'pose_frames: must be an integer >= 1, got {self.pose_frames!r}')
        if not 0.0 <= self.margin_stop < 1.0:
            problems.append(f'margin_stop: must be in [0, 1) (a fraction of r), got '
                            f'{self.margin_stop!r}')
        if not self.margin_stop <= self.margin_warn < 1.0:
            problems.append(f'margin_warn: must be in [margin_stop, 1) (a fraction of r), got '
                            f'{self.margin_warn!r}')
        return problems

    def validated(self) -> 'SafetyLimits':
        problems = self.check()
        if problems:
            raise SwarmTeleopError('; '.join(problems))
        return self


FRAMES_KEPT = 16  # pose stamps the monitor remembers per slave (a count above is 'many')
MAX_STALE_FRAMES = FRAMES_KEPT - 2  # the most frames FrameWatch lets a body miss


@dataclass(frozen=True)
class Trip:
    """Why the swarm was stopped: the rule, the slaves (1-based ids) concerned, in words."""

    rule: str  # 'pose_stale', 'pose_non_finite', 'margin', 'link_at_r', 'command_silent',
    # 'process_ended', 'tracking', 'plant_silent', 'manual'
    slaves: tuple[int, ...]
    reason: str
    t: float  # on the monitor's time base [s]


def operator_scale(margins: np.ndarray, radius: float, limits: SafetyLimits) -> float:
    """Factor in [0, 1] on the operator force from the smallest link margin: 1 above
    ``margin_warn`` r, falling linearly to 0 at ``margin_stop`` r."""
    margins = np.asarray(margins, dtype=float)
    if margins.size == 0:
        return 1.0
    if np.isnan(margins).any():  # a link of unknown length
        return 0.0
    low, high = limits.margin_stop * radius, limits.margin_warn * radius
    smallest = float(margins.min())
    if smallest >= high:
        return 1.0
    if smallest <= low or high <= low:
        return 0.0
    return (smallest - low) / (high - low)


def stale(last_seen: np.ndarray, now: float, timeout: float) -> np.ndarray:
    """Indices whose last sighting is older than ``timeout`` at ``now`` (NaN: never seen,
    not counted: ``SafetyMonitor`` starts every pose's count at the first pose)."""
    last_seen = np.asarray(last_seen, dtype=float)
    return np.flatnonzero(np.isfinite(last_seen) & (now - last_seen > timeout))


def frames_missed(since: np.ndarray, recent: np.ndarray) -> np.ndarray:
    """Per slave i, the most states any other slave j sent after ``since[i]`` (the time
    i's pose became overdue: its last sighting plus the timeout): the count of
    ``recent[j]`` (j's latest stamps, NaN-padded) newer than ``since[i]``, maximised over
    j != i (NaN: never seen, 0). Counting from the deadline, not from the last sighting,
    matters after a stall of the whole machine: the states the others sent before it are
    no evidence that i is gone."""
    since = np.asarray(since, dtype=float)
    recent = np.asarray(recent, dtype=float)
    with np.errstate(invalid='ignore'):
        newer = (recent[None, :, :] > since[:, None, None]).sum(axis=2)  # (i, j)
    np.fill_diagonal(newer, 0)
    return np.where(np.isfinite(since), newer.max(axis=1, initial=0), 0)


@dataclass
class SafetyMonitor:
    """The e-stop state machine of one swarm of ``n`` slaves with tree ``edges`` (0-based
    pairs), radius r. Feed it observations; ``check(now)`` trips the stop on the first rule
    that fails; ``resume(now)`` clears it only when every rule holds again."""

    n: int
    edges: tuple[tuple[int, int], ...]
    radius: float
    limits: SafetyLimits = field(default_factory=SafetyLimits)

    def __post_init__(self) -> None:
        self.limits.validated()
        self.pose_seen = np.full(self.n, np.nan)  # time of the last fresh, finite pose
        self.pose_bad = np.zeros(self.n, dtype=bool)  # the last pose was not finite
        self.pose_came = np.zeros(self.n, dtype=bool)  # a fresh pose has come
        self.recent = np.full((self.n, FRAMES_KEPT), np.nan)  # each slave's latest stamps
        self.slot = np.zeros(self.n, dtype=int)  # where each slave's next stamp goes
        self.command_seen = np.full(self.n, np.nan)
        self.tracking = np.zeros(self.n)  # the last reported tracking error [m]
        self.ended: set[int] = set()  # 0-based slaves whose process ended
        self.ended_processes: set[str] = set()  # any run process the runner reports ended
        self.margins = np.full(len(self.edges), np.inf)
        self.links_came = False  # a link table has come
        self.started = False  # a pose has come: from now on every slave's pose must come
        self.startup_end = np.inf  # the first pose's time plus pose_startup
        self.plant_seen = np.nan  # wall time of the plant's last message
        self.checked_wall = -np.inf  # wall time of the previous check
        self.trip: Trip | None = None
        self.history: list[Trip] = []
        # slaves reported lost (report): 0-based -> the stamp their next state must pass
        self.awaiting: dict[int, float] = {}

    # --- observations -----------------------------------------------------------------------
    def pose(self, i: int, t: float, position: np.ndarray) -> None:
        """A pose of slave i (0-based) at time t."""
        finite = bool(np.all(np.isfinite(position)))
        self.pose_bad[i] = not finite
        if not self.started:
            self.started = True
            self.startup_end = t + self.limits.pose_startup
            # the others' counted from the first pose, after the start-up allowance
            self.pose_seen[np.isnan(self.pose_seen)] = self.startup_end
        if finite:
            self.pose_seen[i] = t
            self.pose_came[i] = True
            if i in self.awaiting and t > self.awaiting[i]:
                del self.awaiting[i]
        self.recent[i, self.slot[i]] = t
        self.slot[i] = (self.slot[i] + 1) % FRAMES_KEPT

    def command(self, i: int, t: float) -> None:
        """Slave i commanded a force at time t (a slave whose process had ended is back)."""
        self.command_seen[i] = t
        self.ended.discard(i)

    def links(self, margins: np.ndarray, t: float) -> None:
        """The tree links' margins r - |x_i - x_j| [m], in ``edges`` order."""
        self.margins = np.asarray(margins, dtype=float)
        self.links_came = True

    def plant_alive(self, wall: float) -> None:
        """The plant published something at wall time ``wall``."""
        self.plant_seen = wall

    def tracking_error(self, i: int, error: float) -> None:
        self.tracking[i] = error

    def process_ended(self, i: int) -> None:
        self.ended.add(i)

    def process_died(self, name: str) -> None:
        """A run process (a network, a bridge, slaves) ended: always a reason to stop."""
        self.ended_processes.add(name)

    # --- rules --------------------------------------------------------------------------------
    def problems(self, now: float, wall: float | None = None, strict: bool = False
                 ) -> list[Trip]:
        """Every rule that fails at ``now`` (``wall``: the wall clock, for the plant's
        silence; None: not checked; ``strict``: a pose is stale by its age alone, whatever
        the frames, as a resume requires). Empty: all hold."""
        lim, found = self.limits, []

        def ids(indices) -> tuple[int, ...]:
            return tuple(int(i) + 1 for i in indices)

        bad = np.flatnonzero(self.pose_bad)
        if bad.size:
            found.append(Trip('pose_non_finite', ids(bad), f'non-finite pose of slaves '
                              f'{_names(ids(bad))}', now))
        old = stale(self.pose_seen, now, lim.pose_timeout)
        if not strict:
            # within the start-up allowance no pose is stale by its age (every stream is
            # still being matched; on robots the bridges' frame rule, FrameWatch, judges
            # from the first frame); a resume (strict) judges the real age
            seen = np.maximum(self.pose_seen, self.startup_end)
            old = stale(seen, now, lim.pose_timeout)
            overdue = seen + lim.pose_timeout
            old = old[frames_missed(overdue, self.recent)[old] >= lim.pose_frames]
        elif self.started:  # a resume needs a pose of every slave, a new one of the lost
            old = np.union1d(old, np.flatnonzero(~self.pose_came))
            old = np.union1d(old, sorted(self.awaiting)).astype(int)
        if old.size:
            found.append(Trip('pose_stale', ids(old), f'no fresh pose of slaves '
                              f'{_names(ids(old))} for more than {lim.pose_timeout:g} s', now))
        # silent only as far as the previous check heard: a checker that stalled runs its
        # timer before the states queued meanwhile (rclpy takes ready timers first); one CI
        # run's first stop was plant_silent where the runner's report of a killed network
        # was due within milliseconds, as such a stall of the watchdog would make it
        if wall is not None and np.isfinite(self.plant_seen) and \
                min(wall, self.checked_wall) - self.plant_seen > lim.plant_timeout:
            found.append(Trip('plant_silent', (), f'no state from the plant for more than '
                              f'{lim.plant_timeout:g} s', now))
        silent = stale(self.command_seen, now, lim.command_timeout)
        if not lim.stop_on_slave_death:
            silent = np.setdiff1d(silent, sorted(self.ended))
        if silent.size:
            found.append(Trip('command_silent', ids(silent), f'no command from slaves '
                              f'{_names(ids(silent))} for more than {lim.command_timeout:g} s',
                              now))
        if self.ended and lim.stop_on_slave_death:
            gone = tuple(sorted(i + 1 for i in self.ended))
            found.append(Trip('process_ended', gone, f'the process of slaves {_names(gone)} '
                              'ended', now))
        if self.ended_processes:
            found.append(Trip('process_ended', tuple(sorted(i + 1 for i in self.ended)),
                              f'process {", ".join(sorted(self.ended_processes))} ended',
                              now))
        at_r = np.flatnonzero(~(self.margins > 0.0))  # NaN counts as at r
        low = np.flatnonzero(self.margins < lim.margin_stop * self.radius)
        for rule, which, what in (('link_at_r', at_r, 'at or beyond r'),
                                  ('margin', np.setdiff1d(low, at_r),
                                   f'within {lim.margin_stop:g} r of r')):
            if which.size:
                pairs = [self.edges[k] for k in which]
                slaves = tuple(sorted({int(v) + 1 for pair in pairs for v in pair}))
                links = ', '.join(f'{a + 1}-{b + 1}' for a, b in pairs)
                found.append(Trip(rule, slaves, f'tree links {links} {what}', now))
        off = np.flatnonzero(self.tracking > lim.tracking_error)
        if off.size:
            found.append(Trip('tracking', ids(off), f'slaves {_names(ids(off))} more than '
                              f'{lim.tracking_error:g} m from their reference', now))
        return found

    def check(self, now: float, wall: float | None = None) -> Trip | None:
        """Trip the e-stop on the first failing rule; returns the new trip (None when it
        was already stopped or every rule holds)."""
        if self.trip is not None:
            return None
        found = self.problems(now, wall)
        if wall is not None:
            self.checked_wall = max(self.checked_wall, wall)
        if not found:
            return None
        self.trip = found[0]
        self.history.append(self.trip)
        return self.trip

    def stop(self, now: float, reason: str = 'stopped by request') -> Trip | None:
        """A manual stop (the ``safety/stop`` service); None when already stopped."""
        return self.report(Trip('manual', (), reason, now))

    def report(self, trip: Trip, last_states: dict[int, float] | None = None
               ) -> Trip | None:
        """A stop another node raised (a robot bridge whose body lost its frames,
        ``FrameWatch``): latched as if a rule here had tripped; None when already stopped.
        ``last_states`` (1-based slave -> the stamp of its last state before the loss, or
        -inf): a resume waits for a newer state of each, even one the age rule would not
        call stale yet (the bridge saw the loss before the age rule could)."""
        for slave, stamp in (last_states or {}).items():
            if 1 <= slave <= self.n:
                self.awaiting[slave - 1] = stamp
        if self.trip is not None:
            return None
        self.trip = trip
        self.history.append(trip)
        return trip

    def resume(self, now: float, wall: float | None = None) -> tuple[bool, str]:
        """Clear the stop if every rule holds now: (done, why not / what was cleared). A
        slave's process that ended stays a reason until it commands again (``command``)."""
        if self.trip is None:
            return True, 'not stopped'
        found = self.problems(now, wall, strict=True)
        reasons = ([] if self.started else ['no pose has come yet']) + [t.reason for t in found]
        if reasons:  # every reason at once (a short margin is one even before any pose)
            return False, 'refused: ' + '; '.join(reasons)
        cleared, self.trip = self.trip, None
        return True, f'resumed (was: {cleared.reason})'

    @property
    def stopped(self) -> bool:
        return self.trip is not None

    def missing_inputs(self) -> list[str]:
        """What the rules have not seen yet (empty: every slave's pose and a link table
        came, so every rule judges real data): until then a robot must not move."""
        missing = [f'a pose of slave {i + 1}' for i in np.flatnonzero(~self.pose_came)]
        return missing + ([] if self.links_came else ['a link table'])

    def margin_scale(self) -> float:
        """The operator-force factor from the link margins alone (the stop is separate)."""
        return operator_scale(self.margins, self.radius, self.limits)

    def scale(self) -> float:
        """The operator-force factor now: 0 while stopped, else ``margin_scale``."""
        return 0.0 if self.trip is not None else self.margin_scale()


class FrameWatch:
    """Lost motion-capture bodies, judged on the frames themselves (a robot bridge process).

    A body is lost once it missed ``frames[i]`` frames that another body of the same
    motion-capture system got: that body got ``frames[i]`` + 1 frames stamped after the lost
    body's last one (its newest is not counted: the lost body's frame of that instant may
    still be on its way, on its own topic). Stamps are the motion-capture driver's (one
    clock for every body: vrpn_mocap and natnet_ros2 stamp at receipt), so a stall of the
    reading process, which delays every body's frames alike, is no loss (frames stamped
    alike count one by one here; the robot bridge passes one frame per stamp). Every body
    must come through the same path: a body whose frames arrive ``frames[i]`` frames later
    than another's would be lost on every frame (the bridge groups bodies by driver and
    declared latency). A body that sends a frame again is back. With one body there is
    nothing to compare with: nothing is ever lost (the watchdog's
    ``pose_stale`` rule still judges it). Non-finite frames are not frames: the caller does
    not pass them.
    """

    KEPT = FRAMES_KEPT  # stamps kept per body: the most frames a body may be allowed to miss

    def __init__(self, frames: dict[int, int] | None = None) -> None:
        """``frames``: body id -> frames it may miss (0: never lost); more with ``add``."""
        self.ids: list[int] = []
        self.index: dict[int, int] = {}
        self.allowed = np.zeros(0)
        self.last = np.zeros(0)  # each body's newest stamp [s]
        self.recent = np.zeros((0, self.KEPT))  # each body's latest stamps
        self.slot = np.zeros(0, dtype=int)
        self.lost = np.zeros(0, dtype=bool)
        for body, count in (frames or {}).items():
            self.add(body, count)

    def add(self, body: int, frames: int) -> None:
        """Watch ``body``, which may miss ``frames`` frames (0: never lost)."""
        if isinstance(frames, bool) or not (isinstance(frames, int) and
                                            0 <= frames <= MAX_STALE_FRAMES):
            raise SwarmTeleopError(f'stale_frames: must be an integer in [0, '
                                   f'{MAX_STALE_FRAMES}], got {frames!r}')
        if body in self.index:
            raise SwarmTeleopError(f'FrameWatch: body {body} is watched already')
        self.index[body] = len(self.ids)
        self.ids.append(body)
        self.allowed = np.append(self.allowed, float(frames))
        self.last = np.append(self.last, np.nan)
        self.recent = np.vstack([self.recent, np.full(self.KEPT, np.nan)])
        self.slot = np.append(self.slot, 0)
        self.lost = np.append(self.lost, False)

    def frame(self, body: int, stamp: float) -> list[int]:
        """A finite frame of ``body`` stamped ``stamp`` [s]: the bodies lost by it (their
        ids, each reported once until it is back)."""
        i = self.index[body]
        self.last[i] = stamp if np.isnan(self.last[i]) else max(self.last[i], stamp)
        self.recent[i, self.slot[i]] = stamp
        self.slot[i] = (self.slot[i] + 1) % self.KEPT
        self.lost[i] = False
        missed = self._missed()
        new = (self.allowed > 0) & ~self.lost & (missed >= self.allowed)
        self.lost |= new
        return [self.ids[k] for k in np.flatnonzero(new)]

    def missed(self, body: int) -> int:
        """Frames ``body`` missed that another got (0 before its first)."""
        return int(self._missed()[self.index[body]])

    def _missed(self) -> np.ndarray:
        return np.maximum(frames_missed(self.last, self.recent) - 1, 0)


def _names(ids: tuple[int, ...]) -> str:
    return ', '.join(str(i) for i in ids)

"""What a slave knows of its initial-tree neighbours: relays matched by stamp, and each link's
state (no ROS, no clock: times are sim-time stamps in ns).

A neighbour is *fresh* while its relay is current (at most ``fresh_age`` old: 0 in lockstep,
``stale_after`` in realtime); once it stops arriving (out of range, dropped, dead) it is
*held* at its last position for ``hold_time``; after that the link is *lost* and the neighbour
is left out of theta_i and K_i until its data comes back.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from . import smallvec, topics

FRESH, HELD, LOST = topics.NEIGHBOUR_FRESH, topics.NEIGHBOUR_HELD, topics.NEIGHBOUR_LOST
HISTORY = 64  # relays kept per neighbour to match them to own states by stamp


@dataclass
class NeighbourLink:
    """One neighbour: its recent relays and the data the last computed step used."""

    dim: int
    history: deque = field(default_factory=lambda: deque(maxlen=HISTORY))
    dropped: int = -1  # newest step announced as dropped
    stamp: int = -1  # stamp of the position in use
    position: np.ndarray = None  # type: ignore[assignment]
    status: int = FRESH

    def __post_init__(self) -> None:
        if self.position is None:
            self.position = np.full(self.dim, np.nan)

    def relay_for(self, t: int) -> tuple[int, np.ndarray] | None:
        """The newest relay (stamp, position) stamped at or before t."""
        for stamp, position in reversed(self.history):
            if stamp <= t:
                return stamp, position
        return None

    def has(self, t: int) -> bool:
        """Whether step t's relay is here, or was announced as dropped."""
        relay = self.relay_for(t)
        return self.dropped == t or (relay is not None and relay[0] == t)


class NeighbourTracker:
    """The initial-tree neighbours of one slave (0-based ids)."""

    def __init__(self, neighbours: list[int], dim: int) -> None:
        self.neighbours = list(neighbours)
        self.links = {j: NeighbourLink(dim) for j in self.neighbours}

    def on_relay(self, j: int, t: int, position: np.ndarray) -> bool:
        """Keep a relay; False if it is unusable (non-finite) or not newer than the last."""
        history = self.links[j].history
        if not smallvec.finite(position) or (history and t <= history[-1][0]):
            return False
        history.append((t, np.asarray(position, dtype=float)))
        return True

    def on_dropped(self, j: int, t: int) -> None:
        """Lockstep: step t's relay from j was dropped by the network; do not wait for it."""
        self.links[j].dropped = max(self.links[j].dropped, t)

    def expected(self, last_computed: int) -> list[int]:
        """Neighbours whose relay for the next step should come: those whose link delivered
        at the last step (fresh, or announced dropped), and all of them before the first step
        (at t = 0, or when joining a running swarm), so a restarted slave's first force uses
        the data the law would."""
        if last_computed < 0:
            return list(self.neighbours)
        return [j for j, link in self.links.items()
                if link.status == FRESH or link.dropped == last_computed]

    def ready(self, t: int, last_computed: int) -> bool:
        """Every expected relay of step t is here (or announced dropped)."""
        return all(self.links[j].has(t) for j in self.expected(last_computed))

    def take(self, t: int) -> None:
        """For step t, each neighbour's newest relay stamped at or before t."""
        for link in self.links.values():
            relay = link.relay_for(t)
            if relay is not None:
                link.stamp, link.position = relay

    def update(self, t: int, fresh_age: int, hold_time: int,
               own_position: np.ndarray | None = None,
               radius: float | None = None) -> list[tuple[int, int]]:
        """Each link's status at step t from the age of its data; returns the changes
        (neighbour, new status).

        Given ``own_position`` and ``radius``, a held neighbour whose last position is r or
        more away is lost at once: it could not be heard from there, and the law is defined
        only for links shorter than r (psi of (2) and the gain of (19) blow up just beyond
        it). This matters after a long outage, when a slave moved while cut off.
        """
        changes = []
        for j, link in self.links.items():
            age = t - link.stamp if link.stamp >= 0 else None
            if age is not None and age <= fresh_age:
                status = FRESH
            elif age is not None and age <= hold_time and not self._beyond(
                    link, own_position, radius):
                status = HELD
            else:
                status = LOST
            if status != link.status:
                changes.append((j, status))
                link.status = status
        return changes

    @staticmethod
    def _beyond(link: NeighbourLink, own_position: np.ndarray | None,
                radius: float | None) -> bool:
        if own_position is None or radius is None:
            return False
        return smallvec.distance(own_position, link.position) >= radius

    def usable(self) -> np.ndarray:
        """Positions of the neighbours not lost, shape (k, n)."""
        rows = [link.position for link in self.links.values() if link.status != LOST]
        dim = next(iter(self.links.values())).dim if self.links else 0
        return np.array(rows).reshape(-1, dim)

    def report(self, x: np.ndarray) -> list[tuple[float, int]]:
        """(distance to the held position, or NaN once lost; status) per neighbour."""
        return [(smallvec.distance(x, link.position) if link.status != LOST
                 else float('nan'), link.status) for link in self.links.values()]

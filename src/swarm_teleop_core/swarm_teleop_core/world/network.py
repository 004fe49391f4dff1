"""The network between the slaves when the plant does not step with it (robots, emulated
robots): states arrive from any source, one at a time, and are relayed as they arrive.

What it decides, as ``RelayNetwork`` does for the simulator's steps: a state of slave j goes
to each tree neighbour i only while |x_i - x_j| < r (their newest states) and j is not
absent (dead, reported by the runner, or silent for ``silent_after``); each directed relay
is dropped with its probability or delayed by a number of j's states (seeded, so a run with
the same arrivals repeats). The link table and the status counters come from the newest
states. No ROS here: ``world_sim_node.swarm_network`` moves the data.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..graph import Tree
from .relays import LinkFaults


@dataclass(frozen=True)
class Relay:
    """``receiver`` gets ``sender``'s position of time ``stamp`` [ns]."""

    receiver: int
    sender: int
    stamp: int
    position: np.ndarray


class StateNetwork:
    """Range relay, fault injection and absent slaves over asynchronously arriving states."""

    def __init__(self, tree: Tree, radius: float, dim: int, faults: LinkFaults,
                 silent_after_ns: int, seed: int = 0) -> None:
        self.tree, self.radius, self.dim = tree, float(radius), dim
        self.faults = faults
        self.silent_after_ns = int(silent_after_ns)
        self.rng = np.random.default_rng(seed)
        n = tree.n_nodes
        self.positions = np.full((n, dim), np.nan)
        self.velocities = np.zeros((n, dim))
        self.stamps = np.full(n, -1, dtype=np.int64)
        self.received = np.full(n, -1, dtype=np.int64)  # wall ns of the newest state
        self.dead = np.zeros(n, dtype=bool)
        self.neighbours: list[list[int]] = [[] for _ in range(n)]
        for i, j in tree.edges:
            self.neighbours[i].append(j)
            self.neighbours[j].append(i)
        self.pending: dict[tuple[int, int], deque] = {key: deque() for key in faults}
        self.dropped = 0
        self.relayed = 0
        self.rejected = 0

    def silent(self, now_ns: int) -> np.ndarray:
        """Slaves absent: dead, never heard, or no state for ``silent_after``."""
        quiet = (self.received < 0) | (now_ns - self.received > self.silent_after_ns)
        return self.dead | quiet

    def in_range(self, i: int, j: int) -> bool:
        """|x_i - x_j| < r on the newest states (False while either is unknown)."""
        d = self.positions[i] - self.positions[j]
        return bool(np.sqrt(d @ d) < self.radius)

    def state(self, sender: int, stamp: int, position: np.ndarray, velocity: np.ndarray,
              now_ns: int) -> list[Relay]:
        """A new state of ``sender`` (0-based): the relays to send now. Non-finite or not
        newer than the last one: rejected (counted), nothing relayed."""
        x = np.asarray(position, dtype=float)[:self.dim]
        if stamp <= self.stamps[sender] or x.shape[0] != self.dim or \
                not np.all(np.isfinite(x)):
            self.rejected += 1
            return []
        self.positions[sender] = x
        self.velocities[sender] = np.asarray(velocity, dtype=float)[:self.dim]
        self.stamps[sender] = stamp
        self.received[sender] = now_ns
        gone = self.silent(now_ns)
        out = []
        for receiver in self.neighbours[sender]:
            drop, delay = self.faults[(receiver, sender)]
            queue = self.pending[(receiver, sender)]
            reach = self.in_range(receiver, sender) and not gone[sender]
            if reach:
                if drop > 0.0 and self.rng.random() < drop:
                    self.dropped += 1
                else:
                    queue.append((delay, stamp, x.copy()))
            kept: deque = deque()
            while queue:
                left, t, p = queue.popleft()
                if left <= 0:
                    if reach:
                        out.append(Relay(receiver, sender, t, p))
                else:
                    kept.append((left - 1, t, p))
            self.pending[(receiver, sender)] = kept
        self.relayed += len(out)
        return out

    def lengths(self) -> np.ndarray:
        """Tree link lengths on the newest states (NaN while an end is unknown)."""
        return self.tree.link_lengths(self.positions)

    def rates(self) -> np.ndarray:
        """d|x_i - x_j|/dt of every tree link on the newest states."""
        return self.tree.link_rates(self.positions, self.velocities)

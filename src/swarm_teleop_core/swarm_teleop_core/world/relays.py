"""Relayed poses: range-gated, through injected per-link drops and delays (seeded)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..errors import SwarmTeleopError
from ..graph import Tree

LinkFaults = dict[tuple[int, int], tuple[float, int]]


def parse_link_faults(tree: Tree, drop: float, delay: int, spec: str) -> LinkFaults:
    """(drop probability, delay steps) per directed relay (receiver, sender), 0-based: the
    defaults on every link, overridden by ``spec`` = "i-j:drop:delay;..." (1-based ids)."""
    def check(p: float, d: int, where: str) -> tuple[float, int]:
        if not (0.0 <= p <= 1.0) or d < 0:
            raise SwarmTeleopError(f'parameter {where}: drop must be in [0, 1] and delay >= 0, '
                                   f'got {p!r}, {d!r}')
        return p, d
    default = check(drop, delay, 'relay_drop_probability/relay_delay_steps')
    faults: LinkFaults = {}
    for i, j in tree.edges:
        faults[(i, j)] = faults[(j, i)] = default
    for item in filter(None, (part.strip() for part in spec.split(';'))):
        try:
            link, p, d = item.split(':')
            a, b = (int(v) - 1 for v in link.split('-'))
            value = check(float(p), int(d), f'link_faults ({item!r})')
        except ValueError:
            raise SwarmTeleopError(f'parameter link_faults: {item!r} is not "i-j:drop:delay"'
                                   ) from None
        if (a, b) not in faults:
            raise SwarmTeleopError(f'parameter link_faults: {a + 1}-{b + 1} is not a tree link')
        faults[(a, b)] = faults[(b, a)] = value
    return faults


@dataclass(frozen=True)
class Delivery:
    """A relay to publish: ``receiver`` gets ``sender``'s pose of ``step`` (``position``), or,
    with ``position`` None, a notice that this step's relay was dropped."""

    receiver: int
    sender: int
    step: int
    position: np.ndarray | None


class RelayNetwork:
    """Relays decided once per step, in a fixed order, so seeded runs repeat exactly."""

    def __init__(self, tree: Tree, faults: LinkFaults, seed: int = 0) -> None:
        self.tree = tree
        self.faults = faults
        self.rng = np.random.default_rng(seed)
        self.pending: dict[tuple[int, int], deque] = {key: deque() for key in faults}
        self.dropped = 0

    def in_range(self, lengths: np.ndarray, radius: float) -> dict[tuple[int, int], bool]:
        """Directed links whose length is below r (the sole condition to communicate)."""
        out = {}
        for (i, j), length in zip(self.tree.edges, lengths):
            out[(i, j)] = out[(j, i)] = bool(length < radius)
        return out

    def step(self, k: int, positions: np.ndarray, lengths: np.ndarray, radius: float,
             gone: np.ndarray, announce_drops: bool) -> list[Delivery]:
        """The relays to publish at step k. Out of range, or from a ``gone`` sender, nothing is
        sent; a dropped relay with no delay is announced when ``announce_drops`` (lockstep, so
        the receiver does not wait for it); a delayed one leaves ``delay`` steps later, if its
        link is in range then."""
        reach = self.in_range(lengths, radius)
        out = []
        for (receiver, sender), (drop, delay) in self.faults.items():
            queue = self.pending[(receiver, sender)]
            if reach[(receiver, sender)] and not gone[sender]:
                if drop > 0.0 and self.rng.random() < drop:
                    self.dropped += 1
                    if delay == 0 and announce_drops:
                        out.append(Delivery(receiver, sender, k, None))
                else:
                    queue.append((k + delay, k, positions[sender].copy()))
            while queue and queue[0][0] <= k:
                _, step, position = queue.popleft()
                if reach[(receiver, sender)]:
                    out.append(Delivery(receiver, sender, step, position))
        return out

"""The network for non-simulated plants (``world.network.StateNetwork``): range relay within
r on the newest states, injected drops and delays, dead and silent senders."""

from __future__ import annotations

import numpy as np
from swarm_teleop_core.graph import Tree
from swarm_teleop_core.world.network import StateNetwork
from swarm_teleop_core.world.relays import parse_link_faults

TREE = Tree(3, [(0, 1), (1, 2)])
MS = 1_000_000


def _net(drop=0.0, delay=0, spec=''):
    return StateNetwork(TREE, 1.0, 2, parse_link_faults(TREE, drop, delay, spec),
                        silent_after_ns=500 * MS, seed=3)


def _feed(net, positions, t, now):
    out = []
    for j, x in enumerate(positions):
        out += net.state(j, t, np.array(x), np.zeros(2), now)
    return out


def test_relays_only_within_r_and_to_tree_neighbours():
    net = _net()
    _feed(net, [[0, 0], [0.5, 0], [1.7, 0]], 1, 1)
    relays = _feed(net, [[0, 0], [0.5, 0], [1.7, 0]], 2, 2)
    pairs = sorted((r.receiver, r.sender) for r in relays)
    assert pairs == [(0, 1), (1, 0)]  # 1-2 is 1.2 long: out of range; 0-2 no tree link
    assert all(r.stamp == 2 for r in relays)
    np.testing.assert_allclose(net.lengths(), [0.5, 1.2])


def test_delay_counts_sender_states_and_drops_are_counted():
    net = _net(delay=2)
    got = []
    for t in range(1, 6):
        got += [r.stamp for r in _feed(net, [[0, 0], [0.5, 0], [0.9, 0]], t, t)
                if (r.receiver, r.sender) == (1, 0)]
    # slave 1 is unknown when slave 0 first reports (no range yet); then each relay leaves
    # two of its sender's states later
    assert got == [2, 3]
    dropped = _net(drop=1.0)
    _feed(dropped, [[0, 0], [0.5, 0], [0.9, 0]], 1, 1)
    assert not _feed(dropped, [[0, 0], [0.5, 0], [0.9, 0]], 2, 2)
    assert dropped.dropped > 0


def test_dead_silent_stale_and_non_finite():
    net = _net()
    _feed(net, [[0, 0], [0.5, 0], [0.9, 0]], 1, 1)
    net.dead[0] = True
    assert not net.state(0, 2, np.array([0.0, 0.0]), np.zeros(2), 2)
    net.dead[0] = False
    assert net.silent(600 * MS)[0]  # no state for more than silent_after
    assert not net.state(1, 1, np.array([0.5, 0.0]), np.zeros(2), 3)  # not newer
    assert not net.state(1, 5, np.array([np.nan, 0.0]), np.zeros(2), 3)
    assert net.rejected == 2

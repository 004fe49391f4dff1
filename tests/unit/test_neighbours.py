"""A slave's view of its neighbours: stamp matching and the fresh / held / lost rules."""

from __future__ import annotations

import numpy as np

from swarm_teleop_core.neighbours import FRESH, HELD, LOST, NeighbourTracker

H = 20_000_000  # 20 ms in ns
HOLD = 25 * H  # 0.5 s


def _tracker() -> NeighbourTracker:
    return NeighbourTracker([1, 4], dim=2)


def test_a_step_is_ready_once_every_expected_relay_of_it_is_in():
    nb = _tracker()
    assert nb.expected(last_computed=-1) == [1, 4]  # the first step waits for everyone
    nb.on_relay(1, 0, np.array([1.0, 0.0]))
    assert not nb.ready(0, -1)
    nb.on_relay(4, 0, np.array([0.0, 1.0]))
    assert nb.ready(0, -1) and not nb.ready(H, -1)


def test_relays_are_matched_by_stamp_not_by_arrival():
    nb = _tracker()
    for t, x in ((0, 0.0), (H, 1.0), (2 * H, 2.0)):
        nb.on_relay(1, t, np.array([x, 0.0]))
    assert nb.links[1].relay_for(H)[0] == H
    np.testing.assert_array_equal(nb.links[1].relay_for(H + 1)[1], [1.0, 0.0])
    assert nb.links[1].relay_for(-1) is None
    assert not nb.on_relay(1, H, np.array([5.0, 0.0]))  # not newer than the last: ignored
    assert not nb.on_relay(1, 3 * H, np.array([np.nan, 0.0]))  # unusable
    nb.take(H)
    assert nb.links[1].stamp == H and nb.links[4].stamp == -1


def test_fresh_then_held_then_lost_then_back_in_lockstep():
    nb = _tracker()
    nb.on_relay(1, 0, np.array([1.0, 0.0]))
    nb.on_relay(4, 0, np.array([0.0, 1.0]))
    nb.take(0)
    assert nb.update(0, fresh_age=0, hold_time=HOLD) == []
    # neighbour 4 goes silent: held while its data is at most hold_time old, then lost
    for k in range(1, 40):
        nb.on_relay(1, k * H, np.array([1.0, 0.0]))
        nb.take(k * H)
        changes = nb.update(k * H, fresh_age=0, hold_time=HOLD)
        if k == 1:
            assert changes == [(4, HELD)]
        elif k == 26:
            assert changes == [(4, LOST)]
        else:
            assert changes == []
    assert nb.usable().shape == (1, 2)  # the lost neighbour is left out of the law
    assert np.isnan(nb.report(np.zeros(2))[1][0]) and nb.report(np.zeros(2))[1][1] == LOST
    nb.on_relay(1, 40 * H, np.array([1.0, 0.0]))
    nb.on_relay(4, 40 * H, np.array([0.0, 1.0]))
    nb.take(40 * H)
    assert nb.update(40 * H, 0, HOLD) == [(4, FRESH)]
    assert nb.usable().shape == (2, 2)


def test_after_the_first_step_only_fresh_or_dropped_links_are_waited_for():
    nb = _tracker()
    nb.links[4].status = HELD
    assert nb.expected(last_computed=H) == [1]
    nb.on_dropped(4, H)  # the network announced step H's relay from 4 as dropped
    assert nb.expected(last_computed=H) == [1, 4]
    assert nb.links[4].has(H) and not nb.links[4].has(2 * H)
    nb.on_dropped(4, 0)  # an older notice does not move it back
    assert nb.links[4].dropped == H


def test_realtime_freshness_allows_stale_after():
    nb = _tracker()
    nb.on_relay(1, 0, np.array([1.0, 0.0]))
    nb.on_relay(4, 0, np.array([0.0, 1.0]))
    nb.take(0)
    assert nb.update(2 * H, fresh_age=2 * H, hold_time=HOLD) == []
    assert nb.update(3 * H, fresh_age=2 * H, hold_time=HOLD) == [(1, HELD), (4, HELD)]


def test_a_held_neighbour_r_or_more_away_is_lost_at_once():
    """After an outage a slave may have drifted: a held position r or more away could not be
    heard and lies outside the law's domain (psi and the gain blow up just beyond r)."""
    nb = _tracker()
    nb.on_relay(1, 0, np.array([0.9, 0.0]))
    nb.on_relay(4, 0, np.array([0.0, 0.5]))
    nb.take(0)
    assert nb.update(0, 0, HOLD, np.zeros(2), radius=1.0) == []
    nb.take(H)  # no relay of step 1: both held, the own position moved by 0.15
    own = np.array([-0.15, 0.0])
    assert nb.update(H, 0, HOLD, own, radius=1.0) == [(1, LOST), (4, HELD)]
    np.testing.assert_array_equal(nb.usable(), [[0.0, 0.5]])
    # without a position and a radius only the age counts (as before)
    nb2 = _tracker()
    nb2.on_relay(1, 0, np.array([0.9, 0.0]))
    nb2.on_relay(4, 0, np.array([0.0, 0.5]))
    nb2.take(0)
    nb2.update(0, 0, HOLD)
    assert nb2.update(H, 0, HOLD) == [(1, HELD), (4, HELD)]

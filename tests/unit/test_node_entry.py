"""The node entry's signal handling: first signal stops the spin loop, a second interrupts a
stuck callback, and during the teardown further signals are ignored."""

from __future__ import annotations

import signal

import pytest

from swarm_ros_common.entry import _StopSignal, TEARDOWN_LIMIT


def test_a_second_signal_interrupts_but_not_during_the_teardown():
    stop = _StopSignal()
    stop(signal.SIGINT, None)
    assert stop.received == signal.SIGINT
    with pytest.raises(KeyboardInterrupt):
        stop(signal.SIGTERM, None)  # Ctrl-C twice: a stuck callback is interrupted
    stop.tearing_down = True
    stop(signal.SIGTERM, None)  # a script's trap after Ctrl-C: the teardown goes on
    assert stop.received == signal.SIGINT and 0 < TEARDOWN_LIMIT < 30

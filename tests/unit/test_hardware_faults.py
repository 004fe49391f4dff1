"""Faults injected into the emulated hardware (swarm_teleop_core.emulation)."""

from __future__ import annotations

import numpy as np
import pytest
from swarm_teleop_core.emulation import DiffDriveFleet, FaultInjector, HardwareFault, \
    parse_faults


def test_a_fault_spec_reads_as_windows_on_the_run_clock():
    faults = parse_faults('2:dropout:4:1; 1:nan:2.5:0.5;3:stuck_wheel:0:inf', 3)
    assert faults == (HardwareFault(1, 'dropout', 4.0, 1.0), HardwareFault(0, 'nan', 2.5, 0.5),
                      HardwareFault(2, 'stuck_wheel', 0.0, float('inf')))
    assert not faults[0].active(3.99) and faults[0].active(4.0) and not faults[0].active(5.0)
    assert parse_faults('', 3) == ()


@pytest.mark.parametrize('spec, message', [
    ('2:dropout:4', 'a fault is "K:kind:start:duration"'),
    ('4:dropout:4:1', "robot '4' is not a slave id in 1..3"),
    ('1:melt:4:1', 'kind must be one of dropout, frozen, nan, stuck_wheel'),
    ('1:nan:x:1', 'start and duration must be numbers'),
    ('1:nan:1:0', 'duration positive'),
])
def test_a_bad_fault_spec_names_the_entry_and_why(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_faults(spec, 3)


def test_dropout_nan_and_frozen_poses_change_only_their_robot_and_window():
    injector = FaultInjector(parse_faults('1:dropout:1:1;2:nan:1:1;3:frozen:1:1', 4), 4)
    seen, xy, th = np.ones(4, dtype=bool), np.arange(8.0).reshape(4, 2), np.zeros(4)
    s0, x0, _ = injector.frame(0.5, seen, xy, th)
    assert s0.all() and np.array_equal(x0, xy)
    s1, x1, t1 = injector.frame(1.0, seen, xy, th)
    assert list(s1) == [False, True, True, True] and np.isnan(x1[1]).all()
    assert np.array_equal(x1[2], xy[2]) and np.array_equal(x1[3], xy[3])
    _, x2, _ = injector.frame(1.5, seen, xy + 1.0, th + 0.3)
    assert np.array_equal(x2[2], xy[2])  # frozen where the window began
    assert np.array_equal(x2[3], xy[3] + 1.0)
    _, x3, _ = injector.frame(2.0, seen, xy + 2.0, th)
    assert np.array_equal(x3, xy + 2.0)  # every window over


def test_a_stuck_wheel_makes_the_robot_turn_instead_of_driving_straight():
    fleet = DiffDriveFleet(np.zeros((2, 2)), np.zeros(2))
    injector = FaultInjector(parse_faults('2:stuck_wheel:0:10', 2), 2)
    for k in range(100):
        t = k * 0.01
        fleet.stuck = injector.stuck(t)
        for i in (0, 1):
            fleet.command(i, 0.2, 0.0, t)
        fleet.step(0.01, t)
    assert abs(fleet.th[0]) < 1e-9 and fleet.xy[0, 0] > 0.1
    assert abs(fleet.th[1]) > 0.1 and fleet.xy[1, 0] < fleet.xy[0, 0]

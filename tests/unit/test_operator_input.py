"""Operator input devices -> velocity command -> bounded force (no ROS)."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core.operator_input import command_force, describe_command, joy_velocity, \
    JoyMapping, key_layout, KEY_LAYOUTS, KeyCommand, press

finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=3, max_size=3), st.floats(0.0, 100.0),
       st.floats(1e-3, 50.0))
def test_the_force_never_exceeds_f_bar_and_keeps_the_commanded_direction(v, scale, f_bar):
    f = command_force(np.array(v), scale, f_bar)
    assert np.linalg.norm(f) <= f_bar * (1 + 1e-12)
    wanted = scale * np.array(v)
    if np.linalg.norm(wanted) <= f_bar:
        np.testing.assert_allclose(f, wanted)
    else:  # saturated: same direction
        np.testing.assert_allclose(f / np.linalg.norm(f), wanted / np.linalg.norm(wanted),
                                   atol=1e-12)


def test_wasd_keys_move_change_speed_and_quit():
    layout = key_layout('wasd')
    c = press(layout, 'w', KeyCommand(speed=0.5))
    np.testing.assert_allclose(c.velocity, [0.5, 0, 0])
    c = press(layout, '+', c)
    assert c.speed == pytest.approx(0.625)
    c = press(layout, 'd', c)
    np.testing.assert_allclose(c.velocity, [0, -0.625, 0])
    assert press(layout, 'x', c) == c  # not a key of the layout: nothing happens
    assert not press(layout, ' ', c).velocity.any()
    assert press(layout, 'q', c).quit and press(layout, '\x03', c).quit


def test_teleop_twist_keyboards_layout_holonomic():
    layout = key_layout('twist_keyboard')
    c = KeyCommand(speed=1.0)
    for key, expected in (('i', [1, 0, 0]), (',', [-1, 0, 0]), ('j', [0, 1, 0]),
                          ('l', [0, -1, 0]), ('u', [1, 1, 0]), ('.', [-1, -1, 0]),
                          ('J', [0, 1, 0]), ('>', [-1, -1, 0]), ('t', [0, 0, 1]),
                          ('b', [0, 0, -1])):
        np.testing.assert_allclose(press(layout, key, c).velocity, expected, err_msg=key)
    moving = press(layout, 'i', c)
    assert press(layout, 'q', moving).speed == pytest.approx(1.1)  # q: faster, not quit
    assert press(layout, 'z', moving).speed == pytest.approx(0.9)
    assert not press(layout, 'k', moving).velocity.any()
    assert not press(layout, 'p', moving).velocity.any()  # any other key stops
    assert press(layout, '\x03', moving).quit  # Ctrl-C quits


def test_an_unknown_layout_is_named_with_the_choices():
    with pytest.raises(ValueError, match="must be one of wasd, twist_keyboard, got 'dvorak'"):
        key_layout('dvorak')
    assert set(KEY_LAYOUTS) == {'wasd', 'twist_keyboard'}


def test_joy_moves_only_with_the_deadman_and_scales_like_teleop_twist_joy():
    mapping = JoyMapping(axis=(1, 0, -1), scale=(0.5, 0.25, 0.5), turbo_scale=(2.0, 1.0, 1.0),
                         enable_button=0, turbo_button=3)
    axes = [0.4, -1.0, 0.7]
    np.testing.assert_allclose(joy_velocity(mapping, axes, [1, 0, 0, 0]), [-0.5, 0.1, 0.0])
    np.testing.assert_allclose(joy_velocity(mapping, axes, [0, 0, 0, 1]), [-2.0, 0.4, 0.0])
    assert not joy_velocity(mapping, axes, [0, 0, 0, 0]).any()  # deadman released
    assert not joy_velocity(mapping, axes, []).any()  # no buttons at all
    free = JoyMapping(require_enable=False)
    np.testing.assert_allclose(joy_velocity(free, [0.2], []), [0.0, 0.1, 0.0])  # axis 1 absent
    assert not joy_velocity(free, [float('nan'), float('nan')], []).any()


def test_joy_mapping_problems_name_the_parameter():
    assert JoyMapping().check() == []
    problems = JoyMapping(axis=(1, -3, -1), scale=(float('inf'), 1, 1), enable_button=-1,
                          turbo_button=-1).check()
    assert any(p.startswith('scale_linear: must be finite') for p in problems)
    assert any(p.startswith('axis_linear.y: must be an index') for p in problems)
    assert any(p.startswith('enable_button: require_enable_button needs') for p in problems)


def test_the_command_line_shows_the_force_against_its_bound():
    line = describe_command(np.array([2.0, 0.0, 0.0]), 5.0, 5.0, 2)
    assert line == ('command v = [+2.00, +0.00] m/s -> f = [+5.00, +0.00] N, |f| 5.00 <= '
                    'f_bar 5 N (saturated)')

"""Operator input devices -> velocity command -> bounded force (no ROS)."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core.operator_input import describe_command, describe_tracking, \
    feedforward_gain, joy_velocity, JoyMapping, key_layout, KEY_LAYOUTS, KeyCommand, press, \
    tracking_force

finite = st.floats(-1e6, 1e6, allow_nan=False)


vectors = st.lists(finite, min_size=3, max_size=3).map(np.array)


@settings(max_examples=200, deadline=None)
@given(vectors, vectors, st.floats(0.0, 100.0), st.floats(0.0, 100.0), st.floats(1e-3, 50.0))
def test_the_tracking_force_never_exceeds_f_bar_and_keeps_its_direction(
        v_cmd, v_1, gain, ff, f_bar):
    """Assumption 2 whatever slave 1 does: |f| <= f_bar, and saturation keeps the direction
    of c v_cmd + k_v (v_cmd - v_1)."""
    f = tracking_force(v_cmd, v_1, gain, ff, f_bar)
    assert np.linalg.norm(f) <= f_bar * (1 + 1e-12)
    wanted = ff * v_cmd + gain * (v_cmd - v_1)
    if np.linalg.norm(wanted) <= f_bar:
        np.testing.assert_allclose(f, wanted)
    else:
        np.testing.assert_allclose(f * np.linalg.norm(wanted), wanted * np.linalg.norm(f),
                                   atol=1e-9 * np.linalg.norm(wanted) * f_bar)


def test_tracking_by_hand():
    """Hand-computed: c = 5 / 0.5 = 10 N s/m; at rest a 0.2 m/s command asks 10 * 0.2 + 5 *
    0.2 = 3 N; at the commanded speed only the feed-forward is left (2 N, the travelling
    force); faster than the command the feedback brakes; beyond f_bar it saturates."""
    c = feedforward_gain(5.0, 0.5)
    assert c == pytest.approx(10.0)
    v = np.array([0.2, 0.0])
    np.testing.assert_allclose(tracking_force(v, np.zeros(2), 5.0, c, 5.0), [3.0, 0.0])
    np.testing.assert_allclose(tracking_force(v, v, 5.0, c, 5.0), [2.0, 0.0])
    np.testing.assert_allclose(tracking_force(v, np.array([0.4, 0.0]), 5.0, c, 5.0), [1.0, 0.0])
    np.testing.assert_allclose(tracking_force(np.zeros(2), np.array([0.0, 0.3]), 5.0, c, 5.0),
                               [0.0, 0.0])  # a zero command lets go: f = 0, no brake
    np.testing.assert_allclose(tracking_force(np.array([0.0, 1.0]), np.zeros(2), 5.0, c, 5.0),
                               [0.0, 5.0])  # 15 N asked: f_bar
    # no steady-state speed in the design: feedback alone
    assert feedforward_gain(5.0, None) == 0.0 and feedforward_gain(5.0, float('nan')) == 0.0
    assert feedforward_gain(5.0, 0.0) == 0.0


def test_the_feedforward_is_the_travelling_force_of_the_law():
    """c = f_bar / v_ss: the steady push state's speed is linear in the force while K_i stays
    near K_i(0), so c v is the force that holds the swarm at v (following.steady_push_state
    on an explicit design: within 2 % from a tenth of f_bar to f_bar)."""
    from pathlib import Path
    from swarm_teleop_core.autodesign import make_design
    from swarm_teleop_core.following import steady_push_state
    from swarm_teleop_core.scenario import load_scenario
    root = Path(__file__).resolve().parents[2]
    scenario = load_scenario(root / 'config' / 'scenarios' / 'baseline_push.yaml')
    design = make_design(scenario)
    unit = np.eye(scenario.dim)[0]
    top = steady_push_state(design, scenario.tree, scenario.f_bar * unit)
    assert top.converged
    c = feedforward_gain(scenario.f_bar, top.speed)
    for fraction in (0.1, 0.5):
        state = steady_push_state(design, scenario.tree, fraction * scenario.f_bar * unit)
        assert state.converged
        assert c * state.speed == pytest.approx(fraction * scenario.f_bar, rel=0.02)


def test_the_tracking_status_line():
    line = describe_tracking(np.array([0.3, 0.0, 0.0]), 0.29, 0.655, 'm', 2)
    assert line == 'command [+0.30, +0.00] = 0.30 m/s, swarm 0.29 m/s, limit 0.66 m/s'
    line = describe_tracking(np.array([0.9, 0.0, 0.0]), None, 0.655, 'rad', 2)
    assert line == ('command [+0.90, +0.00] = 0.90 rad/s, swarm - rad/s, limit 0.66 rad/s '
                    '(beyond the limit: the swarm follows at about it)')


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


def test_the_command_line_shows_the_command_and_the_bound():
    line = describe_command(np.array([2.0, 0.0, 0.0]), 5.0, 2)
    assert line == ('command v = [+2.00, +0.00] m/s (speed 2.00 m/s), tracked by the bridge '
                    'with |f| <= f_bar 5 N')

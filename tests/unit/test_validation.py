"""The validation profiles for late data: directions, magnitudes and delays (hand-derived)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.law import swarm_theta
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.validation import validate_profiles, validation_delays, \
    validation_profiles

from .design_checks import NOTE_PICKS

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(ROOT / 'config' / 'scenarios' / 'default.yaml')
DESIGN = theorem1_design(DEFAULT, HeuristicParameters.from_mapping(NOTE_PICKS[2][0], 6))


def _profiles():
    return {p.name: p.force for p in validation_profiles(DEFAULT, DESIGN)}


def test_delays_are_the_design_delay_and_beyond():
    assert validation_delays(0) == [0]
    assert validation_delays(1) == [1, 2, 3]
    assert validation_delays(4) == [4, 6, 8]


def test_sustained_pushes_and_square_waves():
    p = _profiles()
    x, v = DEFAULT.positions, np.zeros_like(DEFAULT.positions)
    np.testing.assert_allclose(p['push along f'](0.0, x, v), [5.0, 0.0])
    np.testing.assert_allclose(p['push against f'](3.0, x, v), [-5.0, 0.0])
    across = p['push across f'](1.0, x, v)
    assert np.linalg.norm(across) == pytest.approx(5.0) and across[0] == pytest.approx(0.0)
    square = p['square wave along f, half-period 1 s']
    np.testing.assert_allclose([square(t, x, v)[0] for t in (0.1, 0.9, 1.1, 2.5)],
                               [5.0, 5.0, -5.0, 5.0])


def test_adversarial_operators():
    """Slave 1 at (0, 0) with neighbours 2 at (0.7, 0) and 3 at (-0.7, 0); move 3 to (-0.2, 0.9)
    (|x_13| = 0.922 > 0.7): the pull is along x_1 - x_3, away from slave 3. The s_1 push is
    along xdot_1 + sigma theta_1 (6)."""
    p = _profiles()
    x = DEFAULT.positions.copy()
    x[2] = [-0.2, 0.9]
    v = np.zeros_like(x)
    away = np.array([0.2, -0.9]) / np.linalg.norm([0.2, -0.9])
    np.testing.assert_allclose(p['pull slave 1 along its longest link'](0.0, x, v), 5.0 * away)
    v[0] = [0.3, -0.1]
    s_1 = v[0] + DESIGN.sigma * swarm_theta(x, DEFAULT.tree, DESIGN.P, DESIGN.Q, DESIGN.r)[0]
    np.testing.assert_allclose(p['push along s_1'](0.0, x, v), 5.0 * s_1 / np.linalg.norm(s_1))


def test_a_design_that_loses_links_late_fails_validation():
    """The note's row 3 pick (corrected K_1) keeps links at 20 ms with relays up to 20 periods
    late under every profile; at 100 ms with relays 2 periods late it loses them, and the
    verdict names the profile and the delay."""
    ok = validate_profiles(DEFAULT, DESIGN, 0.02, 10)
    assert ok['links_kept'] and ok['runs'] == 3 * len(validation_profiles(DEFAULT, DESIGN))
    bad = validate_profiles(DEFAULT, DESIGN, 0.1, 2)
    assert not bad['links_kept'] and bad['failed']['max_link_distance'] >= DEFAULT.radius
    assert bad['failed']['relay_delay_steps'] == 2 and bad['failed']['profile'] == 'push along f'

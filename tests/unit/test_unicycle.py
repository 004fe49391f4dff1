"""The unicycle model: the dynamic extension (m h'' = u at the look-ahead point, any heading,
at rest and moving), the radius allowance r - 2d, and its scenario keys."""

from __future__ import annotations

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from swarm_teleop_core.models import MODELS, Unicycle
from swarm_teleop_core.models.unicycle import centre_point, extension_accelerations, \
    integrate_extension, lookahead_point, lookahead_velocity
from swarm_teleop_core.scenario import parse_scenario, ScenarioError

D = 0.05


def _lookahead_acceleration(th, v, w, dv, dw, d):
    """h'' from the unicycle kinematics by central differences of h(t) along (v, w) with
    accelerations (dv, dw): p' = v e, th' = w, integrated finely (independent of the
    formula under test)."""
    def h_at(t):
        steps = 400
        dt = t / steps if t else 0.0
        p, a, vv, ww = np.zeros(2), th, v, w
        for _ in range(steps):
            p = p + dt * (vv + 0.5 * dt * dv) * np.array([math.cos(a + 0.5 * dt * ww),
                                                          math.sin(a + 0.5 * dt * ww)])
            a += dt * (ww + 0.5 * dt * dw)
            vv += dt * dv
            ww += dt * dw
        return p + d * np.array([math.cos(a), math.sin(a)])
    eps = 1e-3
    return (h_at(eps) - 2 * h_at(0.0) + h_at(-eps)) / eps ** 2


def test_extension_by_hand_at_rest_heading_north():
    # th = pi/2: e = (0, 1), n = (-1, 0). At rest, a = u / m = (2, 0) / 2 = (1, 0):
    # v' = a.e + d w^2 = 0, w' = (a.n - v w) / d = -1 / 0.05 = -20.
    dv, dw = extension_accelerations(np.array([2.0, 0.0]), 2.0, math.pi / 2, 0.0, 0.0, D)
    assert dv == pytest.approx(0.0, abs=1e-12)
    assert dw == pytest.approx(-20.0)


def test_extension_by_hand_moving():
    # th = 0: e = (1, 0), n = (0, 1); v = 0.2, w = 1, a = (0.5, 0.3) (m = 1):
    # v' = 0.5 + 0.05 * 1 = 0.55; w' = (0.3 - 0.2 * 1) / 0.05 = 2.
    dv, dw = extension_accelerations(np.array([0.5, 0.3]), 1.0, 0.0, 0.2, 1.0, D)
    assert dv == pytest.approx(0.55)
    assert dw == pytest.approx(2.0)


@settings(max_examples=40, deadline=None)
@given(th=st.floats(-math.pi, math.pi), v=st.floats(-0.3, 0.3), w=st.floats(-2.0, 2.0),
       ux=st.floats(-2.0, 2.0), uy=st.floats(-2.0, 2.0), m=st.floats(0.5, 3.0))
def test_extension_makes_m_hddot_equal_u(th, v, w, ux, uy, m):
    u = np.array([ux, uy])
    dv, dw = extension_accelerations(u, m, th, v, w, D)
    hdd = _lookahead_acceleration(th, v, w, float(dv), float(dw), D)
    np.testing.assert_allclose(m * hdd, u, atol=2e-4 * (1 + abs(w) ** 2 + abs(dw) * D))


@settings(max_examples=200, deadline=None)
@given(hx=st.floats(-5, 5), hy=st.floats(-5, 5), gx=st.floats(-5, 5), gy=st.floats(-5, 5),
       a=st.floats(-10, 10), b=st.floats(-10, 10), d=st.floats(0.001, 0.2),
       r=st.floats(0.5, 3.0))
def test_bodies_within_r_when_lookahead_points_within_r_minus_2d(hx, hy, gx, gy, a, b, d, r):
    hi, hj = np.array([hx, hy]), np.array([gx, gy])
    if not np.linalg.norm(hi - hj) < r - 2 * d:
        return  # only the premise's cases (hypothesis draws many)
    pi, pj = centre_point(hi, a, d), centre_point(hj, b, d)
    assert np.linalg.norm(pi - pj) < r


def test_centre_and_lookahead_invert_and_velocity():
    p = np.array([0.3, -0.2])
    h = lookahead_point(p, 0.7, D)
    np.testing.assert_allclose(centre_point(h, 0.7, D), p)
    np.testing.assert_allclose(lookahead_velocity(0.0, 0.2, 1.0, D), [0.2, 0.05])


def test_integration_clips_and_reports():
    model = Unicycle(mass=1.0, lookahead=D, v_max=0.22, w_max=2.84)
    step = integrate_extension(np.array([0.1, 0.0]), model, 0.0, 0.0, 0.0, 0.02)
    assert step.v == pytest.approx(0.002) and step.w == 0.0 and not step.saturated
    step = integrate_extension(np.array([100.0, 100.0]), model, 0.0, 0.2, 0.0, 0.02)
    assert step.v == 0.22 and step.w == 2.84 and step.saturated_v and step.saturated_w


def _scenario(**slave):
    entry = {'model': 'unicycle', 'mass': 1.0, 'lookahead': 0.05, 'heading': 0.0,
             'v_max': 0.22, 'w_max': 2.84}
    entry.update(slave)
    return {'dim': 2, 'radius': 1.0, 'epsilon': 0.28,
            'slaves': [dict(entry, position=[0.0, 0.0]), dict(entry, position=[0.6, 0.0])],
            'tree': [[1, 2]], 'operator': {'f_bar': 1.0, 'profile': [
                {'until': 1.0, 'force': [1.0, 0.0]}]},
            'control': {'period': 0.02, 'design': 'auto'},
            'sim': {'duration': 2.0, 'timestep': 0.0005}}


def test_scenario_designs_with_r_minus_2d_at_lookahead_points():
    assert set(MODELS['unicycle'].keys) | {'model', 'position'} == \
        {'model', 'mass', 'lookahead', 'heading', 'v_max', 'w_max', 'position'}
    s = parse_scenario(_scenario(heading=math.pi / 2))
    assert s.radius == pytest.approx(0.9) and s.comm_radius == 1.0
    np.testing.assert_allclose(s.positions, [[0.0, 0.05], [0.6, 0.05]], atol=1e-12)
    assert isinstance(s.slave_models[0], Unicycle) and s.point_masses_only


def test_scenario_initial_lookahead_link_beyond_r_minus_2d_minus_eps():
    data = _scenario()
    data['slaves'][1]['position'] = [0.65, 0.0]  # 0.65 >= 1 - 0.1 - 0.28 = 0.62
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, 'u.yaml')
    assert 'r - 2d - epsilon' in str(err.value) and '0.62' in str(err.value)


def test_scenario_unicycle_problems_at_once():
    data = _scenario(v_max=-1.0, heading='north', velocity=[0.0, 0.0])
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, 'u.yaml')
    text = str(err.value)
    assert 'v_max' in text and 'heading' in text and 'velocity' in text

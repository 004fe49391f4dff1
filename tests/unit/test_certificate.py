"""The Lyapunov certificate of Theorem 1: dV/dt <= -rho V + |f|^2 / (4 Gamma), evaluated exactly.

Point-mass slaves (M_i = m_i I, C_i = 0). At a configuration the margin is a quadratic in the
velocities, so its worst case over every velocity and every force is exact (certificate.py).
The same checks fail with (22) as printed: the tests show both sides.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hypothesis import example, find, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core import certificate as cert
from swarm_teleop_core.autodesign import AutoOptions, make_design
from swarm_teleop_core.design import damping_margin, HeuristicParameters, theorem1_design
from swarm_teleop_core.law import swarm_theta
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .strategies import heuristic_picks, tree_scenarios

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / 'config' / 'scenarios').glob('*.yaml'))
POINT_MASS_SCENARIOS = [p for p in SCENARIOS if load_scenario(p).point_masses_only]
TOLERANCE = 1e-9


def _design(scenario, pick, gain_form='corrected'):
    return theorem1_design(scenario, HeuristicParameters.from_mapping(pick, scenario.n_slaves),
                           gain_form=gain_form)


def _safe_configuration(scenario, rng, reach=0.999):
    """Positions whose every tree link is shorter than ``reach`` r: random link vectors laid
    out from slave 1 along the tree."""
    n, dim, r = scenario.n_slaves, scenario.dim, scenario.radius
    x = np.zeros((n, dim))
    placed = {0}
    frontier = [0]
    while frontier:
        i = frontier.pop()
        for j in scenario.tree.neighbours[i]:
            if j not in placed:
                direction = rng.normal(size=dim)
                direction /= np.linalg.norm(direction)
                x[j] = x[i] + direction * reach * r * rng.uniform() ** 0.5
                placed.add(j)
                frontier.append(j)
    return x


def _adversarial_states(scenario, design):
    """The issue's state: x = 0.05 x(0), every s_i = 0 but s_1, which is aligned with f at
    magnitudes around f_bar / (2 (K_1 + D_1)); |f| = f_bar."""
    x = 0.05 * scenario.positions
    th = swarm_theta(x, scenario.tree, design.P, design.Q, design.r)
    direction = np.zeros(scenario.dim)
    direction[0] = 1.0
    f = scenario.f_bar * direction
    base = scenario.f_bar / (2.0 * (design.K0[0] + design.D[0]))
    for factor in (0.25, 0.5, 1.0, 2.0, 4.0):
        v = -design.sigma * th
        v[0] = v[0] + factor * base * direction
        yield x, v, f


def _scale(scenario, design, x, v, f):
    """Size of the terms in the margin, for a relative tolerance."""
    models = scenario.slave_models
    return 1.0 + abs(cert.lyapunov_rate(x, v, f, design, scenario.tree, models)) + \
        abs(design.rho * cert.lyapunov(x, v, design, scenario.tree, models))


def _rk4_state(scenario, design, x, v, f, dt):
    def deriv(state):
        xs, vs = state
        return vs, cert.closed_loop_acceleration(xs, vs, f, design, scenario.tree,
                                                 scenario.masses)
    k1 = deriv((x, v))
    k2 = deriv((x + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1]))
    k3 = deriv((x + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1]))
    k4 = deriv((x + dt * k3[0], v + dt * k3[1]))
    return (x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


STIFF_PAIR = {  # found by hypothesis in CI: V' ~ -4e6, where a fixed relative tolerance failed
    'name': 'stiff_pair', 'dim': 2, 'radius': 0.5, 'epsilon': 0.125,
    'slaves': [{'mass': 0.5247914532927936, 'position': [0.0, 0.0]},
               {'mass': 1.7199053588004087,
                'position': [0.02277789852314726, -0.023932759715966433]}],
    'tree': [[1, 2]],
    'operator': {'f_bar': 3.0, 'profile': [{'until': 4.0, 'force': [0.8016, 2.8909]},
                                           {'until': 8.0, 'force': [0.0, 0.0]}]},
    'control': {'period': 0.02, 'design': 'auto'},
    'sim': {'duration': 8.0, 'timestep': 0.0005}}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree_scenarios(max_n=6), heuristic_picks, st.integers(0, 2 ** 31 - 1))
@example(STIFF_PAIR, {'rho': 1.0, 'sigma': 1.0, 'eta': 0.03125, 'gamma': 1.0, 'zeta': 1.0,
                      'Gamma': 1.0, 'B': 1.0, 'q_fraction': 0.5}, 2)
def test_lyapunov_rate_is_the_time_derivative_of_v_along_the_closed_loop(data, pick, seed):
    s = parse_scenario(data)
    d = _design(s, pick)
    if not d.feasible:
        return
    rng = np.random.default_rng(seed)
    x = _safe_configuration(s, rng, reach=0.9)
    v = rng.normal(size=x.shape)
    f = rng.normal(size=s.dim)
    f *= s.f_bar * rng.uniform() / np.linalg.norm(f)
    rate = cert.lyapunov_rate(x, v, f, d, s.tree, s.masses)
    dt = 1e-5 / (1.0 + np.max(np.abs(d.gains().D)) + np.max(np.abs(d.K0)))

    def central(step: float) -> float:
        forward = cert.lyapunov(*_rk4_state(s, d, x, v, f, step), d, s.tree, s.masses)
        backward = cert.lyapunov(*_rk4_state(s, d, x, v, f, -step), d, s.tree, s.masses)
        return (forward - backward) / (2 * step)
    coarse, fine = central(dt), central(dt / 2)
    numeric = (4 * fine - coarse) / 3  # Richardson: the dt^2 error term cancels
    # the tolerance is the numeric derivative's own error estimate (truncation: how much
    # halving the step moved it; round-off: V's last digits over the step), not a guess
    v0 = abs(cert.lyapunov(x, v, d, s.tree, s.masses))
    error = abs(coarse - fine) + 1e3 * np.finfo(float).eps * v0 / dt
    assert abs(rate - numeric) <= 1e-6 * abs(rate) + error + 1e-9


def test_the_quadratic_forms_are_exact_and_the_worst_force_is_worst() -> None:
    """The closed-form quadratics in s = v + sigma theta equal the direct margins."""
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'baseline_push.yaml')
    d = _design(s, s.design)
    rng = np.random.default_rng(3)
    x = _safe_configuration(s, rng)
    offset = d.sigma * swarm_theta(x, s.tree, d.P, d.Q, d.r)

    def margin(v):
        return cert.certificate_margin(x, v, cert.worst_force(x, v, d, s.tree), d, s.tree,
                                       s.masses)
    q = cert.margin_quadratic(x, d, s.tree, s.masses)
    m = cert.mismatch_quadratic(x, d, s.tree, s.masses)
    for _ in range(5):
        sliding = rng.normal(size=x.shape)
        v = sliding - offset
        assert q(sliding) == pytest.approx(margin(v), rel=1e-9, abs=1e-9)
        assert m(sliding) == pytest.approx(cert.mismatch_residual(x, v, d, s.tree, s.masses),
                                           rel=1e-9, abs=1e-9)
        f_star = cert.worst_force(x, v, d, s.tree)
        for _ in range(5):
            f = f_star + rng.normal(size=s.dim)
            assert cert.certificate_margin(x, v, f, d, s.tree, s.masses) <= margin(v) + 1e-12
    # the supremum is attained at s* = -A^-1 b / 2 and nothing random beats it
    s_star = -0.5 * np.linalg.solve(q.A, q.b)
    assert q(s_star) == pytest.approx(q.supremum(), rel=1e-9, abs=1e-12)
    assert max(q(s_star + rng.normal(size=s_star.shape)) for _ in range(20)) < q.supremum()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree_scenarios(max_n=7), heuristic_picks, st.integers(0, 2 ** 31 - 1))
def test_every_corrected_design_meets_the_certificate_at_four_sampled_configurations(
        data, pick, seed):
    """Random trees, masses and radii: the worst case over velocities and forces of
    dV/dt + rho V - |f|^2/(4 Gamma) is <= 0 at four configurations per example (0.05 x(0),
    x(0) and two random ones with links up to 0.999 r) and the margin at random states
    there; ``test_proof.py`` samples many more, over every arm's joint circle."""
    s = parse_scenario(data)
    d = _design(s, pick)
    if not d.feasible:
        return
    rng = np.random.default_rng(seed)
    configurations = [0.05 * s.positions, s.positions, _safe_configuration(s, rng),
                      _safe_configuration(s, rng, reach=0.999)]
    for x in configurations:
        worst = cert.worst_case_margin(x, d, s.tree, s.masses)
        scale = _scale(s, d, x, rng.normal(size=x.shape), np.zeros(s.dim))
        assert worst <= TOLERANCE * scale, (worst, x)
        assert cert.worst_case_mismatch_residual(x, d, s.tree, s.masses) <= TOLERANCE * scale
        for _ in range(3):
            v = rng.normal(size=x.shape) * 10.0 ** rng.uniform(-2, 1)
            f = rng.normal(size=s.dim)
            f *= s.f_bar * rng.uniform() / np.linalg.norm(f)
            assert cert.certificate_margin(x, v, f, d, s.tree, s.masses) <= \
                TOLERANCE * _scale(s, d, x, v, f)


def test_the_same_property_fails_with_22_as_printed() -> None:
    """The property above is not vacuous: with the printed (22) hypothesis finds a random
    design that breaks it (hypothesis.find raises if none is found)."""
    def breaks(example) -> bool:
        data, pick = example
        s = parse_scenario(data)
        d = _design(s, pick, 'printed')
        return d.feasible and cert.worst_case_margin(0.05 * s.positions, d, s.tree,
                                                     s.masses) > 0.0
    find(st.tuples(tree_scenarios(max_n=7), heuristic_picks), breaks,
         settings=settings(max_examples=300, database=None, deadline=None,
                           suppress_health_check=[HealthCheck.too_slow]))


@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.stem)
def test_shipped_designs_meet_the_certificate(path) -> None:
    s = load_scenario(path)
    d = make_design(s)
    assert d.feasible, d.failure
    assert d.gain_form == 'corrected'
    rng = np.random.default_rng(11)
    for x, v, f in _adversarial_states(s, d):
        margin = cert.certificate_margin(x, v, f, d, s.tree, s.slave_models)
        assert margin <= TOLERANCE * _scale(s, d, x, v, f)
    for x in (0.05 * s.positions, s.positions, _safe_configuration(s, rng),
              _safe_configuration(s, rng)):
        assert cert.worst_case_margin(x, d, s.tree, s.slave_models) <= 1e-9
    dbar = damping_margin(s.tree, d.sigma, d.eta, d.gamma, d.zeta, d.B, d.D)
    assert np.all(dbar >= -1e-12 * d.D)


@pytest.mark.parametrize('path', POINT_MASS_SCENARIOS, ids=lambda p: p.stem)
def test_the_printed_k1_breaks_the_certificate_on_the_shipped_scenarios(path) -> None:
    """(22) as printed (Gamma / b_1^2) on the same heuristic pick: some velocity and force make
    dV/dt exceed -rho V + |f|^2/(4 Gamma) (baseline_push: also the issue's adversarial state,
    see the figures test below). The picks are those of the fixed-sample ranking (0d95bb9):
    some picks of the following optimiser keep the printed form's margin negative here too."""
    s = load_scenario(path)
    pick = make_design(s, options=AutoOptions(strategy='ranking'))
    printed = theorem1_design(s, HeuristicParameters(
        rho=pick.rho, sigma=pick.sigma, eta=pick.eta, gamma=pick.gamma, zeta=pick.zeta,
        Gamma=pick.Gamma, B=pick.B, Q=pick.Q), gain_form='printed')
    assert printed.feasible
    b_1 = printed.B[0] + printed.sigma * printed.D[0]
    assert b_1 > 1.0  # the printed gain is smaller exactly when b_1 > 1
    rng = np.random.default_rng(5)
    configurations = [0.05 * s.positions, s.positions] + \
        [_safe_configuration(s, rng) for _ in range(5)]
    assert max(cert.worst_case_margin(x, printed, s.tree, s.masses)
               for x in configurations) > 0.0


# The soft pick of baseline_push.yaml (the one the README's figures quote).
SOFT_PICK = {'rho': 0.0137, 'sigma': 0.0805, 'eta': 1.414, 'gamma': 5.436, 'zeta': 5.853,
             'Gamma': 259.3, 'B': 2.454, 'q_fraction': 0.224}


def test_baseline_push_figures_of_the_erratum() -> None:
    """The figures quoted in the README: at the adversarial state with s_1 = f_bar /
    (2 (K_1 + D_1)), dV/dt = 0.0589 > 0.0241 with (22) as printed, 0.0225 < 0.0241 corrected."""
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'baseline_push.yaml')
    for form, rate_expected, holds in (('printed', 0.0589, False), ('corrected', 0.0225, True)):
        d = _design(s, SOFT_PICK, form)
        x, v, f = list(_adversarial_states(s, d))[2]
        rate = cert.lyapunov_rate(x, v, f, d, s.tree, s.masses)
        bound = -d.rho * cert.lyapunov(x, v, d, s.tree, s.masses) + s.f_bar ** 2 / (4 * d.Gamma)
        assert rate == pytest.approx(rate_expected, abs=5e-4)
        assert bound == pytest.approx(0.0241, abs=5e-4)
        assert (rate <= bound) is holds


# A path 1-2-3 with a small B: b_2 is far larger than b_1 and b_3, so the printed regrouping
# of (22) under-damps the ends (found by a random search over picks).
PATH = {
    'dim': 2, 'radius': 1.0, 'epsilon': 0.2,
    'slaves': [{'mass': 1.4095774787719875, 'position': [0.0, 0.0]},
               {'mass': 0.8955002452002895,
                'position': [0.09955278377170555, -0.020598156754359057]},
               {'mass': 1.9257512505591745,
                'position': [0.02400345191999763, -0.027328531423299565]}],
    'tree': [[1, 2], [2, 3]],
    'operator': {'f_bar': 5.0, 'profile': [{'until': 4.0, 'force': [3.81, 3.2375]}]},
    'control': {'period': 0.02, 'design': {
        'rho': 0.27098367626147213, 'sigma': 0.8805424945289223, 'eta': 0.019700405409094002,
        'gamma': 8.388044675276623, 'zeta': 0.001, 'Gamma': 4.372661639604219,
        'B': 0.03305245613357284, 'q_fraction': 0.5433754016454733}},
    'sim': {'duration': 8.0, 'timestep': 0.0005}}


def test_the_printed_damping_breaks_the_inequality_and_the_corrected_one_holds() -> None:
    s = parse_scenario(PATH)
    printed = _design(s, s.design, 'printed')
    corrected = _design(s, s.design)
    assert printed.feasible and corrected.feasible
    # the condition itself: the printed D leaves Dbar < 0 at the ends, the corrected one not
    slack = damping_margin(s.tree, printed.sigma, printed.eta, printed.gamma, printed.zeta,
                           printed.B, printed.D)
    assert slack.min() < -1.0
    assert damping_margin(s.tree, corrected.sigma, corrected.eta, corrected.gamma,
                          corrected.zeta, corrected.B, corrected.D).min() >= 0.0
    # and what it is for: printed D with the corrected K_1 still breaks (19)/(21) and (25)
    printed_d_only = dataclasses.replace(printed, gain_form='corrected')
    x = 0.3 * s.positions
    assert cert.worst_case_mismatch_residual(x, printed_d_only, s.tree, s.masses) > 1.0
    assert cert.worst_case_margin(x, printed_d_only, s.tree, s.masses) > 1.0
    assert cert.worst_case_mismatch_residual(x, corrected, s.tree, s.masses) < 0.0
    assert cert.worst_case_margin(x, corrected, s.tree, s.masses) < 0.0

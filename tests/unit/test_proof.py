"""The whole-proof certificate (``proof.certify``): right designs pass, each wrong one fails.

Sampling (``proof.sample_configurations``): x(0), 0.05 x(0) and random configurations with slave
1's joints uniform over the circle and every tree link in a random direction with length up to
0.999 r (every fourth sample with every link at 0.999 r). At each, (25) is checked at its exact
worst case over every velocity and every force with M(x), C(x, xdot) of the models, bound (19)
at its worst case over velocities, and bound (18) for every s and xdot. Proposition 1's chain
((4), Delta, V_p(0) + Delta < psi_max, (23)) is recomputed from the paper.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core import certificate as cert
from swarm_teleop_core import design as design_module
from swarm_teleop_core import proof
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.el_plant import ELBackend
from swarm_teleop_core.law import swarm_law
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .strategies import heuristic_picks, tree_scenarios
from .test_certificate import PATH

ROOT = Path(__file__).resolve().parents[2]

# three arms with a heavy outer link and no armature: lambda_2 / lambda_1 = 76
HEAVY_ARM = {'model': 'planar_arm',
             'links': [{'mass': 0.5, 'length': 0.3}, {'mass': 2.0, 'length': 0.6}]}
ARMS = {'dim': 2, 'radius': 0.6, 'epsilon': 0.15,
        'slaves': [dict(HEAVY_ARM, position=[0.0, 0.3]), dict(HEAVY_ARM, position=[0.2, 0.2]),
                   dict(HEAVY_ARM, position=[-0.1, 0.5])],
        'tree': [[1, 2], [1, 3]],
        'operator': {'f_bar': 1.0, 'profile': [{'until': 2.0, 'force': [1.0, 0.0]}]},
        'control': {'period': 0.01, 'design': {
            'rho': 0.03, 'sigma': 0.3, 'eta': 0.05, 'gamma': 0.05, 'zeta': 1.0,
            'Gamma': 10.0, 'B': 3.0, 'q_fraction': 0.1}},
        'sim': {'duration': 4.0, 'timestep': 0.002}}


class WrongBounds:
    """A model whose claimed bounds are wrong (the mutations); dynamics are the true model's."""

    def __init__(self, model, lambdas=None, c=None) -> None:
        self.model, self.lambdas, self.c = model, lambdas, c

    @property
    def inertia_bounds(self):
        return self.lambdas or self.model.inertia_bounds

    @property
    def coriolis_bound(self):
        return self.model.coriolis_bound if self.c is None else self.c


def _arms():
    s = parse_scenario(ARMS)
    return s, HeuristicParameters.from_mapping(s.design, s.n_slaves)


def test_right_arm_design_passes_every_check_of_the_proof() -> None:
    s, pick = _arms()
    d = theorem1_design(s, pick)
    assert d.feasible
    report = proof.certify(s, d, samples=128)
    assert report['ok'], report['failed']
    assert report['checks']['(25) sampled']['worst_scaled_margin'] < 0.0


@pytest.mark.parametrize('path', ['default', 'baseline_push', 'arms_2link', 'arms_3link'])
def test_shipped_designs_pass_the_whole_proof_over_sampled_configurations(path) -> None:
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{path}.yaml')
    d = make_design(s)
    assert d.feasible, d.failure
    report = proof.certify(s, d, samples=64)
    assert report['ok'], (report['failed'], report['checks'])


def test_lambda2_underestimated_as_lambda1_fails_25_over_sampled_arm_configurations() -> None:
    """The issue's trap: a time-domain run cannot tell this design from the right one."""
    s, pick = _arms()
    wrong = [WrongBounds(m, lambdas=(m.inertia_bounds[0],) * 2) for m in s.slave_models]
    d = theorem1_design(s, pick, wrong)
    assert d.feasible  # the design itself sees nothing wrong
    report = proof.certify(s, d)
    assert not report['checks']['(25) sampled']['ok']
    assert not report['checks']['(19) sampled']['ok']
    assert not report['checks']['P.1, P.3 bounds']['ok']
    status = {k['name']: k['status'] for k in report['conditions']}
    assert status['P.1'] == status['(25)'] == status['(19)'] == 'violated'


def test_c_zero_fails_bound_18_directly_where_25_has_slack() -> None:
    s, pick = _arms()
    d = theorem1_design(s, pick, [WrongBounds(m, c=0.0) for m in s.slave_models])
    assert d.feasible
    report = proof.certify(s, d)
    assert report['checks']['(25) sampled']['ok']  # slack: (25) alone would pass it
    assert not report['checks']['(18) sampled']['ok']
    status = {k['name']: k['status'] for k in report['conditions']}
    assert status['P.3'] == status['(18)'] == 'violated' and not report['ok']
    assert report['checks']['(18) sampled']['smallest_scaled_gap'] < -0.5
    # and with the model's c, bound (18) holds at every sampled configuration
    assert proof.certify(s, theorem1_design(s, pick))['checks']['(18) sampled']['ok']


@pytest.mark.parametrize('path', ['default', 'baseline_push'])
def test_gamma_over_b1_squared_in_k1_fails_25_over_sampled_configurations(path) -> None:
    s = load_scenario(ROOT / 'config' / 'scenarios' / f'{path}.yaml')
    d = make_design(s)
    assert d.B[0] + d.sigma * d.D[0] > 1.0  # where the printed K_1 is the smaller one
    mutated = dataclasses.replace(d, gain_form='printed')  # K_1 only: D stays corrected
    report = proof.certify(s, mutated)
    assert not report['checks']['(25) sampled']['ok']
    status = {k['name']: k['status'] for k in report['conditions']}
    assert status['(25)'] == 'violated' and status['(24)'] == 'sampled'  # not proven
    assert set(report['failed']) == {'(24)', '(25)'}


def test_printed_equal_b_damping_used_consistently_fails_22_and_19() -> None:
    """D from the printed (22) and checked by the printed (22) looks fine to the design; the
    proof's Dbar and the sampled bound (19) and (25) show it is not."""
    s = parse_scenario(PATH)
    printed = theorem1_design(s, HeuristicParameters.from_mapping(s.design, s.n_slaves),
                              gain_form='printed')
    assert printed.conditions['(22) Dbar_i >= 0']['ok']  # consistent with itself
    mutated = dataclasses.replace(printed, gain_form='corrected')  # the corrected K_1
    report = proof.certify(s, mutated)
    assert {'(22) Dbar >= 0', '(19)', '(25)'} <= set(report['failed'])
    assert not report['checks']['(19) sampled']['ok']


def test_delta_without_the_operator_term_fails_proposition_1(monkeypatch) -> None:
    """Delta without f_bar^2 / (4 rho Gamma): P is chosen too small for (4)."""
    s, pick = _arms()
    right = theorem1_design(s, pick)
    assert proof.certify(s, right)['ok']
    original = design_module.delta_coefficients

    def without_force(*args):
        alpha, beta, gamma0 = original(*args)
        f_bar, rho, big_gamma = args[5], args[6], args[7]
        return alpha, beta, gamma0 - f_bar ** 2 / (4.0 * rho * big_gamma)
    monkeypatch.setattr(design_module, 'delta_coefficients', without_force)
    wrong = theorem1_design(s, pick)
    assert wrong.feasible and wrong.P < right.P  # (4), not (23), set P here
    report = proof.certify(s, wrong)
    assert {'Delta', '(4) P', 'Vp0 + Delta < psi_max'} <= set(report['failed'])


def test_closed_form_dv_dt_matches_v_along_an_integration_of_the_arm_plant() -> None:
    """dV/dt of ``certificate.lyapunov_rate`` (Mdot from the model, no P.2) against a
    central difference of V along the RK4 integration of M(x) xddot + C xdot = u + f with the
    law evaluated continuously (the step is a few microseconds, so holding u is exact to
    O(dt^2))."""
    s, pick = _arms()
    d = theorem1_design(s, pick)
    models = s.slave_models
    rng = np.random.default_rng(4)
    for x in list(proof.sample_configurations(s, 6, seed=2, reach=0.9))[2:]:
        v = rng.normal(size=x.shape)
        stiffness = 1.0 + float(np.max(swarm_law(x, v, s.tree, d.gains())[1])) + d.D.max()
        f = np.array([0.6, -0.3])
        rate = cert.lyapunov_rate(x, v, f, d, s.tree, models)

        def v_after(dt: float) -> float:
            plant = ELBackend(models, s.dim, abs(dt))
            plant.reset(x, v)
            a = cert.closed_loop_acceleration(x, v, f, d, s.tree, models)
            # forces that give the closed loop's acceleration at (x, v) exactly
            forces = np.einsum('ijk,ik->ij', cert.mass_matrices(x, models), a) + \
                np.stack([m.christoffel(x[i]) @ v[i] @ v[i] for i, m in enumerate(models)])
            if dt < 0:  # backwards in time: y(t) = x(-t) obeys (1) with the same force
                plant.reset(x, -v)  # (C(x, -v)(-v) = C(x, v) v), from velocity -v
            plant.step(forces, abs(dt))
            xs, vs = plant.positions, plant.velocities
            return cert.lyapunov(xs, vs if dt > 0 else -vs, d, s.tree, models)
        dt = 1e-4 / stiffness

        def central(step: float) -> float:
            return (v_after(step) - v_after(-step)) / (2 * step)
        coarse, fine = central(dt), central(dt / 2)
        numeric = (4 * fine - coarse) / 3  # Richardson: the dt^2 term cancels
        assert abs(rate - numeric) <= 1e-6 * abs(rate) + 10 * abs(coarse - fine)
        assert abs(coarse - fine) <= 1e-3 * abs(rate)  # the estimate is itself accurate


def test_design_cli_reports_the_bounds_per_slave_and_the_certificate(tmp_path, capsys) -> None:
    import json

    import yaml

    from swarm_teleop_core.cli.design import main
    path = tmp_path / 'arms.yaml'
    path.write_text(yaml.safe_dump(ARMS))
    assert main([str(path), '--json', '--certify', '8']) == 0
    out = json.loads(capsys.readouterr().out)
    s = parse_scenario(ARMS)
    lam1, lam2 = zip(*(m.inertia_bounds for m in s.slave_models))
    assert out['lambda1'] == list(lam1) and out['lambda2'] == list(lam2)
    assert out['c'] == [m.coriolis_bound for m in s.slave_models]
    assert out['lambda2'][0] / out['lambda1'][0] > 70  # the heavy outer link
    assert out['certificate']['ok'] and out['certificate']['checks']['(25) sampled']['ok']
    kappa = out['conditions']['ISS (Corollary 1)']
    assert kappa['kappa1'] > 4 * (out['B'][0] + out['sigma'] * out['D'][0]) / lam1[0] - 1e-9


@st.composite
def arm_scenarios(draw):
    """A tree scenario of ``tree_scenarios`` whose slaves are random planar arms (n = dim
    links, masses 0.2..3, lengths 0.1..1, armature 0..0.3) or, now and then, point masses."""
    data = draw(tree_scenarios(max_n=5))
    link = st.fixed_dictionaries({'mass': st.floats(0.2, 3.0), 'length': st.floats(0.1, 1.0),
                                  'armature': st.floats(0.0, 0.3)})
    for slave in data['slaves']:
        if draw(st.integers(0, 4)):  # four in five are arms
            slave.pop('mass')
            slave['model'] = 'planar_arm'
            slave['links'] = draw(st.lists(link, min_size=data['dim'],
                                           max_size=data['dim']))
    return data


@settings(max_examples=25, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(arm_scenarios(), heuristic_picks)
def test_every_corrected_arm_design_passes_the_whole_proof_at_sampled_configurations(data,
                                                                                     pick):
    """Random trees of random arms (and point masses) and random picks: every design
    Theorem 1 accepts passes every check of ``certify`` at x(0), 0.05 x(0) and 16 random
    configurations (slave 1 over the circle, links up to 0.999 r), and nothing is refuted.
    A badly conditioned arm (a short link before two long ones: lambda_2 / lambda_1 near 1e4)
    may leave P.1 unproven within the branch-and-bound budget; that is NOT PROVEN, never
    CERTIFIED, and the conditions that rest on it are then only sampled."""
    s = parse_scenario(data)
    d = theorem1_design(s, HeuristicParameters.from_mapping(pick, s.n_slaves))
    if not d.feasible:
        return
    report = proof.certify(s, d, samples=16, seed=1)
    assert all(check['ok'] for check in report['checks'].values()), report['checks']
    assert report['verdict'] in ('CERTIFIED', 'NOT PROVEN'), report['failed']
    assert report['ok'] == (report['verdict'] == 'CERTIFIED')
    assert not [k for k in report['conditions'] if k['status'] == 'violated']

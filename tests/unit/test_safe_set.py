"""The certificate over the safe set (``safe_set``, ``interval``, ``proof.certify``'s
``conditions``): the interval arithmetic encloses, the analytic bound l_i holds, the shipped
designs are proven, and every mutant of the gain law, the design and the arm model is refused.

The mutation suite applies each mutant with ``monkeypatch`` (or a design built with it) to a
shipped scenario's design and requires ``certify`` to refuse it: ``ok`` False and the named
condition ``violated`` (with a configuration) or, where no violation is known, not proven.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from swarm_teleop_core import certificate as cert
from swarm_teleop_core import design as design_module
from swarm_teleop_core import law, proof, safe_set
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.interval import Interval
from swarm_teleop_core.models import planar_arm
from swarm_teleop_core.models.planar_arm import Link, PlanarArm
from swarm_teleop_core.scenario import load_scenario, parse_scenario

from .test_proof import ARMS, WrongBounds

ROOT = Path(__file__).resolve().parents[2]

# ------------------------------------------------------------------------- interval arithmetic

bounds = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def boxes(draw):
    a, b = sorted((draw(bounds), draw(bounds)))
    t = draw(st.floats(0.0, 1.0))
    return a, b, min(max(a + t * (b - a), a), b)  # the point inside the box, after rounding


@settings(max_examples=300, deadline=None)
@given(boxes(), boxes())
def test_every_operation_encloses_its_value_at_every_point(x, y) -> None:
    """f(point) lies in f(box) for +, -, *, /, square, cube, sqrt, cos, sin."""
    X, Y = Interval(x[0], x[1]), Interval(y[0], y[1])
    px, py = x[2], y[2]
    cases = [(X + Y, px + py), (X - Y, px - py), (X * Y, px * py), (X.square(), px * px),
             (X ** 3, px ** 3), (X.cos(), math.cos(px)), (X.sin(), math.sin(px)),
             (2.5 - X, 2.5 - px), (np.float64(3.0) * X, 3.0 * px)]
    if not y[0] <= 0.0 <= y[1]:
        cases.append((X / Y, px / py))
        cases.append((1.0 / Y, 1.0 / py))
    if x[0] >= 0.0:
        cases.append((X.sqrt(), math.sqrt(px)))
    for box, value in cases:
        assert box.lo <= value <= box.hi


def test_cos_contains_its_extrema_and_outward_rounding_is_strict() -> None:
    c = Interval(-0.1, 0.1).cos()
    assert c.hi == 1.0 and c.lo < math.cos(0.1)
    assert Interval(3.0, 3.3).cos().lo == -1.0
    s = Interval(0.1) + Interval(0.2)
    assert s.lo < 0.1 + 0.2 < s.hi  # rounded outward, not to nearest
    with pytest.raises(ZeroDivisionError):
        Interval(1.0) / Interval(-1.0, 1.0)


def test_branch_and_bound_proves_refutes_and_gives_up() -> None:
    x2 = lambda box: (box[0].square() - 2.0 * box[0] + 1.5).certainly_positive()  # noqa: E731
    proven = safe_set.branch_and_bound(np.array([[-3.0]]), np.array([[4.0]]), x2)
    assert proven.proven and proven.boxes > 1
    tight = lambda box: (box[0].square() - 2.0 * box[0] + 1.0).certainly_positive()  # noqa
    refuted = safe_set.branch_and_bound(np.array([[-3.0]]), np.array([[4.0]]), tight,
                                        lambda p: (p[:, 0] - 1.0) ** 2 <= 0.0, budget=2000)
    assert not refuted.proven and refuted.open_box is not None  # touches 0 at x = 1


# ------------------------------------------------------------------ the proof's own dynamics

arms = st.integers(2, 3).flatmap(lambda n: st.lists(
    st.builds(Link, st.floats(0.2, 3.0), st.floats(0.1, 1.0), st.floats(0.0, 0.3)),
    min_size=n, max_size=n)).map(lambda ks: PlanarArm(tuple(ks)))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arms, st.integers(0, 2 ** 31 - 1))
def test_the_proofs_rigid_body_dynamics_equal_the_models(arm, seed) -> None:
    """Two derivations (models/planar_arm.py and safe_set.ArmDynamics) of M and Gamma."""
    dyn = safe_set.ArmDynamics.of(arm.links)
    q = np.random.default_rng(seed).uniform(-7, 7, (16, arm.dof))
    assert np.allclose(dyn.mass_matrix(q), arm.mass_matrix(q), rtol=0, atol=1e-12)
    assert np.allclose(dyn.christoffel(q), arm.christoffel(q), rtol=0, atol=1e-12)
    M, squares = dyn.interval_parts(Interval(q[:, 1:].T, q[:, 1:].T + 1e-3))
    for i in range(arm.dof):
        for j in range(arm.dof):
            assert np.all((M[i][j].lo <= dyn.mass_matrix(q)[:, i, j])
                          & (dyn.mass_matrix(q)[:, i, j] <= M[i][j].hi))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2 ** 31 - 1), st.floats(0.05, 0.999))
def test_the_analytic_bound_l_covers_the_mismatch_at_random_states(seed, reach) -> None:
    """(19'): s_i^T Delta_i <= sum_j l_i(|x_ij|^2) |s_i|^2 + 2 deg_i (eta_i + gamma_i +
    zeta_i) |xdot_i|^2 + sum_j 2 (eta_i + gamma_i) |xdot_j|^2, Delta_i of (10) with the arm
    model, at random configurations (links up to ``reach`` r), velocities and s."""
    s = parse_scenario(ARMS)
    d = theorem1_design(s, HeuristicParameters.from_mapping(s.design, s.n_slaves))
    g = d.gains()
    rng = np.random.default_rng(seed)
    x = list(proof.sample_configurations(s, 1, seed=seed, reach=reach))[-1]
    v = rng.normal(size=x.shape) * rng.uniform(0.01, 10.0)
    th = law.swarm_theta(x, s.tree, g.P, g.Q, g.r)
    theta_dot = (law.theta_jacobian(x, s.tree, g.P, g.Q, g.r) @ v.ravel()).reshape(v.shape)
    for i, model in enumerate(s.slave_models):
        delta = model.mass_matrix(x[i]) @ theta_dot[i] + \
            np.einsum('kjm,m->kj', model.christoffel(x[i]), v[i]) @ th[i]
        si = rng.normal(size=x.shape[1])
        nbrs = s.tree.neighbours[i]
        ell = sum(safe_set.link_bound(float(np.sum((x[i] - x[j]) ** 2)), d.lambda2[i], d.c[i],
                                      d.eta[i], d.gamma[i], d.zeta[i], g.P, g.Q, g.r, 1.0)
                  for j in nbrs)
        budget = (2 * len(nbrs) * (d.eta[i] + d.gamma[i] + d.zeta[i]) * v[i] @ v[i]
                  + sum(2 * (d.eta[i] + d.gamma[i]) * v[j] @ v[j] for j in nbrs))
        assert si @ delta <= ell * si @ si + budget + 1e-12 * (1 + abs(si @ delta))
        # and l_i is below the paper's Lambda_ij: the law's gain covers it
        lam = law.swarm_mismatch_sum(x, s.tree, g)[i]
        assert ell <= lam


def test_the_proofs_minimal_gain_meets_25_exactly_at_sampled_configurations(monkeypatch) -> None:
    """The chain checked numerically: with K_i = sigma sum_j l_i + Gamma_i / b_1
    + rho lambda_i2 / 2 (the smallest gain the proof admits), the exact worst case of (25)
    over velocities and forces is <= 0 at x(0), 0.05 x(0) and 40 random configurations."""
    s = parse_scenario(ARMS)
    d = theorem1_design(s, HeuristicParameters.from_mapping(s.design, s.n_slaves))

    def minimal(d2, lambda2_i, c_i, eta_i, gamma_i, zeta_i, P, Q, r):
        return safe_set.link_bound(d2, lambda2_i, c_i, eta_i, gamma_i, zeta_i, P, Q, r, 1.0)
    monkeypatch.setattr(law, '_mismatch_gain', minimal)
    worst = max(proof._scaled_supremum(cert.margin_quadratic(x, d, s.tree, s.slave_models))
                for x in proof.sample_configurations(s, 40, seed=3))
    assert worst <= 1e-9


# ------------------------------------------------------------------- shipped designs proven

@pytest.fixture(scope='module')
def shipped():
    """The shipped designs (auto search) of a point-mass and an arm scenario."""
    out = {}
    for name in ('default', 'arms_2link'):
        s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
        d = make_design(s)
        assert d.feasible, d.failure
        out[name] = (s, d)
    return out


def _status(report) -> dict[str, str]:
    return {k['name']: k['status'] for k in report['conditions'] + report['model_checks']}


@pytest.mark.parametrize('name', ['default', 'arms_2link'])
def test_shipped_designs_are_proven_over_the_safe_set(shipped, name) -> None:
    s, d = shipped[name]
    report = proof.certify(s, d)
    status = _status(report)
    assert report['ok'] and report['verdict'] == 'CERTIFIED', report['failed']
    for key in ('(25)', '(19)', '(18)', '(24)', 'P.1', 'P.3', '(22) Dbar >= 0', '(23)'):
        assert status[key] == 'proven', key
    assert all(k['method'] for k in report['conditions'])
    assert report['seconds'] > 0


def _pick(d) -> HeuristicParameters:
    """The heuristic parameters of a design (steps 2-5 can be rerun with a mutant)."""
    return HeuristicParameters(rho=d.rho, sigma=d.sigma, eta=d.eta, gamma=d.gamma,
                               zeta=d.zeta, Gamma=d.Gamma, B=d.B, Q=d.Q,
                               K_margin=d.K_margin)


def _redesign(s, d, models=None):
    again = theorem1_design(s, _pick(d), models)
    assert again.feasible, again.failure
    return again


def test_the_rerun_of_steps_2_to_5_reproduces_the_shipped_design(shipped) -> None:
    for s, d in shipped.values():
        again = _redesign(s, d)
        assert np.allclose(again.D, d.D, rtol=1e-12) and math.isclose(again.P, d.P,
                                                                      rel_tol=1e-12)


# ----------------------------------------------------------------------------- the mutants

def _lambda_16_to_4(d2, lambda2_i, c_i, eta_i, gamma_i, zeta_i, P, Q, r):
    den = r * r - d2 + Q
    den4 = (den * den) ** 2
    scale = (P * (r * r + Q)) ** 2
    return (4.0 * lambda2_i ** 2 * scale * d2 ** 2 / (eta_i * den4 * den * den)
            + lambda2_i ** 2 * scale / (gamma_i * den4)
            + c_i ** 2 * scale * d2 / (2.0 * zeta_i * den4))


def test_mutant_lambda_16_to_4_is_refused_with_a_violation(shipped, monkeypatch) -> None:
    s, d = shipped['arms_2link']
    monkeypatch.setattr(law, '_mismatch_gain', _lambda_16_to_4)
    report = proof.certify(s, d)
    status = _status(report)
    assert not report['ok'] and status['(25)'] == 'violated' and status['(24)'] != 'proven'
    at = next(k['at'] for k in report['conditions'] if k['name'] == '(25)')
    assert proof._scaled_supremum(cert.margin_quadratic(np.asarray(at), d, s.tree,
                                                        s.slave_models)) > 0.0


@pytest.mark.parametrize('name', ['default', 'arms_2link'])
def test_mutant_floor_of_24_removed_is_refused(shipped, monkeypatch, name) -> None:
    s, d = shipped[name]
    original = law.coupling_gain

    def no_floor(lambda_sum, sigma, rho, lambda2_i, *rest, **kw):
        return original(lambda_sum, sigma, rho, lambda2_i, *rest, **kw) - 0.5 * rho * lambda2_i
    monkeypatch.setattr(law, 'coupling_gain', no_floor)
    report = proof.certify(s, d, search=0)
    assert not report['ok'] and _status(report)['(24)'] != 'proven'
    assert _status(report)['(25)'] != 'proven'


def test_mutant_k_sign_is_refused_with_a_violation(shipped, monkeypatch) -> None:
    s, d = shipped['default']
    original = law.coupling_gain
    monkeypatch.setattr(law, 'coupling_gain', lambda *a, **k: -original(*a, **k))
    report = proof.certify(s, d)
    assert not report['ok'] and _status(report)['(25)'] == 'violated'


def test_mutant_printed_k1_gamma_over_b1_squared_is_refused(shipped) -> None:
    s, d = shipped['default']
    report = proof.certify(s, dataclasses.replace(d, gain_form='printed'))
    assert not report['ok'] and _status(report)['(25)'] == 'violated'


def test_mutant_psi_max_with_r2_plus_q_is_refused(shipped, monkeypatch) -> None:
    s, d = shipped['default']
    monkeypatch.setattr(design_module, 'psi_max', lambda P, Q, r: P * (r * r + Q) / Q)
    wrong = _redesign(s, d)
    assert wrong.psi_max > d.psi_max  # the guaranteed margin it would report is larger
    report = proof.certify(s, wrong, search=0)
    assert not report['ok'] and _status(report)['psi_max'] == 'violated'


def test_mutant_delta_without_the_operator_term_is_refused(shipped, monkeypatch) -> None:
    s, d = shipped['default']
    original = design_module.delta_coefficients

    def without_force(*args):
        alpha, beta, gamma0 = original(*args)
        return alpha, beta, gamma0 - args[5] ** 2 / (4.0 * args[6] * args[7])
    monkeypatch.setattr(design_module, 'delta_coefficients', without_force)
    report = proof.certify(s, _redesign(s, d), search=0)
    assert not report['ok'] and _status(report)['Delta'] == 'violated'


def test_mutant_printed_dbar_used_consistently_is_refused(shipped, monkeypatch) -> None:
    s, d = shipped['default']
    gains, margin = design_module.damping_gains, design_module.damping_margin
    monkeypatch.setattr(design_module, 'damping_gains',
                        lambda *a, **k: gains(*a[:6], gain_form='printed'))
    monkeypatch.setattr(design_module, 'damping_margin',
                        lambda *a, **k: margin(*a[:7], gain_form='printed'))
    wrong = _redesign(s, d)
    assert wrong.conditions['(22) Dbar_i >= 0']['ok']  # consistent with itself
    report = proof.certify(s, wrong)
    assert not report['ok'] and _status(report)['(22) Dbar >= 0'] == 'violated'


def test_mutant_constant_of_23_is_refused(shipped, monkeypatch) -> None:
    """(23) with 8 lambda_L for 4 lambda_L, on the shipped default pick with P set by (23)
    (a larger rho, so that (23), not (4), binds)."""
    s, d = shipped['default']
    pick = dataclasses.replace(_pick(d), rho=d.rho * 1.5)
    right = theorem1_design(s, pick)
    assert right.feasible
    assert math.isclose(right.P, right.conditions['(23)']['P_min'], rel_tol=1e-8)
    original = design_module.condition23_p
    monkeypatch.setattr(design_module, 'condition23_p', lambda *a: 0.5 * original(*a))
    wrong = theorem1_design(s, pick)
    assert wrong.feasible and wrong.P < right.P
    report = proof.certify(s, wrong, search=0)
    assert not report['ok'] and _status(report)['(23)'] == 'violated'


def test_mutant_lambda2_as_lambda1_is_refused_with_a_violation(shipped) -> None:
    s, d = shipped['arms_2link']
    wrong = _redesign(s, d, [WrongBounds(m, lambdas=(m.inertia_bounds[0],) * 2)
                             for m in s.slave_models])
    status = _status(proof.certify(s, wrong))
    assert status['P.1'] == 'violated' and status['(25)'] == 'violated'


def test_mutant_c_zero_is_refused_with_a_violation(shipped) -> None:
    s, d = shipped['arms_2link']
    wrong = _redesign(s, d, [WrongBounds(m, c=0.0) for m in s.slave_models])
    report = proof.certify(s, wrong)
    status = _status(report)
    assert not report['ok'] and status['P.3'] == 'violated' and status['(18)'] == 'violated'


def test_mutant_rod_inertia_m_l2_over_3_is_refused(shipped, monkeypatch) -> None:
    s, d = shipped['arms_2link']
    original = planar_arm._constants.__wrapped__

    def thirds(links):
        H, T, const, Dm = original(links)
        mass = np.array([k.mass for k in links])
        length = np.array([k.length for k in links])
        extra = T @ np.diag(mass * length ** 2 * (1.0 / 3.0 - 1.0 / 12.0)) @ T.T
        return H, T, const + extra, Dm
    monkeypatch.setattr(planar_arm, '_constants', thirds)
    report = proof.certify(s, d, search=0)
    assert not report['ok']
    assert _status(report)["the slave models' M(x), C(x, v) v = MuJoCo's"] == 'violated'


def test_mutant_c_as_half_mdot_is_refused(shipped, monkeypatch) -> None:
    s, d = shipped['arms_2link']

    def half_mdot(self, x):
        dm = planar_arm._mass_matrix_gradient(planar_arm._constants(self.links),
                                              np.asarray(x, dtype=float))
        return 0.5 * dm  # C(x, y) = Mdot(x, y) / 2: P.2 holds, the dynamics are wrong
    monkeypatch.setattr(PlanarArm, 'christoffel', half_mdot)
    arm = s.slave_models[0]
    skew = arm.mass_matrix_rate(np.ones(2), np.ones(2)) - 2 * np.einsum(
        'kjm,m->kj', arm.christoffel(np.ones(2)), np.ones(2))
    assert np.allclose(skew, -skew.T)  # P.2 still holds
    report = proof.certify(s, d, search=0)
    assert not report['ok']
    assert _status(report)["the slave models' M(x), C(x, v) v = MuJoCo's"] == 'violated'


# ------------------------------------------------------------------------------------ the CLI

def test_design_cli_json_reports_the_conditions(tmp_path, capsys, monkeypatch) -> None:
    import json

    import yaml

    from swarm_teleop_core.cli.design import main
    path = tmp_path / 'arms.yaml'
    path.write_text(yaml.safe_dump(ARMS))
    assert main([str(path), '--json', '--certify', '8']) == 0
    out = json.loads(capsys.readouterr().out)
    conditions = {k['name']: k for k in out['certificate']['conditions']}
    for key in ('(25)', '(19)', '(18)'):
        assert conditions[key]['status'] == 'proven' and conditions[key]['method']
    assert all(k['status'] in ('proven', 'sampled', 'violated')
               for k in out['certificate']['conditions'])
    monkeypatch.setattr(law, '_mismatch_gain', _lambda_16_to_4)
    assert main([str(path), '--certify', '8']) == 2
    text = capsys.readouterr()
    assert 'proof      (24): sampled' in text.out and 'certificate is' in text.err

"""A certificate of the whole proof of Theorem 1 for a design, for any slave models.

Every step is recomputed here from the paper's formulas, independently of ``design.py``:

- the design's bounds cover the models' certified ones (P.1: lambda_i1 <= the model's,
  lambda_i2 >= the model's; P.3: c_i >= the model's);
- step 2: Dbar_k >= 0 of (22) in the form the proof needs (README, "Errata to (22)" item 2);
- Proposition 1's chain: the first inequality of (4) for Q, Delta of step 4
  (1/2 sum_i lambda_i2 / b_i |s_i(0)|^2 + f_bar^2 / (4 rho Gamma)), P > k(Q) Delta (4),
  V_p(0) + Delta < psi_max, and (23);
- sampled over configurations (``sample_configurations``): (25) at its worst case over every
  velocity and every force, with M(x) and C(x, xdot) of the models (``certificate``); bound (19)
  the damping has to cover (``worst_case_mismatch_residual``); and the Coriolis bound (18)
  directly, for every s and xdot (``coriolis_bound_gap``), which (25) may hide when it has slack.
"""

from __future__ import annotations

import math
from typing import Any, Iterator, Sequence

import numpy as np

from . import certificate as cert
from . import safe_set
from .design import Design
from .law import potential_energy, swarm_theta
from .interval import Interval
from .models import model_bounds
from .scenario import Scenario

REACH = 0.999  # the stretched samples: every link at this fraction of r
TOLERANCE = 1e-9


def sample_configurations(scenario: Scenario, count: int, seed: int = 0,
                          reach: float = REACH) -> Iterator[np.ndarray]:
    """x(0), 0.05 x(0), then ``count`` random configurations: slave 1's joints uniform over the
    circle [-pi, pi)^n (every robot's own configuration is then uniform over the circle too,
    x_j = x_1 + link vectors), each tree link a uniform random direction with length
    reach r sqrt(u), u uniform on [0, 1); every fourth sample has every link at exactly
    reach r."""
    yield scenario.positions.copy()
    yield 0.05 * scenario.positions
    rng = np.random.default_rng(seed)
    n, dim, r = scenario.n_slaves, scenario.dim, scenario.radius
    for k in range(count):
        x = np.zeros((n, dim))
        x[0] = rng.uniform(-math.pi, math.pi, dim)
        placed, frontier = {0}, [0]
        while frontier:
            i = frontier.pop()
            for j in scenario.tree.neighbours[i]:
                if j not in placed:
                    direction = rng.normal(size=dim)
                    direction /= np.linalg.norm(direction)
                    length = reach * r * (1.0 if k % 4 == 3 else math.sqrt(rng.uniform()))
                    x[j] = x[i] + direction * length
                    placed.add(j)
                    frontier.append(j)
        yield x


def corrected_damping_margin(scenario: Scenario, design: Design) -> np.ndarray:
    """Dbar_k = D_k - 2 sigma deg_k (eta_k + gamma_k + zeta_k)
    - 2 sigma b_k sum_{i in N_k(0)} (eta_i + gamma_i) / b_i (what (15) with (19) needs)."""
    g = design
    b = g.B + g.sigma * g.D
    out = np.array(g.D, dtype=float)
    for k, neighbours in enumerate(scenario.tree.neighbours):
        out[k] -= 2.0 * g.sigma * len(neighbours) * (g.eta[k] + g.gamma[k] + g.zeta[k])
        out[k] -= 2.0 * g.sigma * b[k] * sum((g.eta[i] + g.gamma[i]) / b[i]
                                             for i in neighbours)
    return out


def proposition1_chain(scenario: Scenario, design: Design) -> dict[str, dict[str, Any]]:
    """(4), Delta, V_p(0) + Delta < psi_max and (23), recomputed from the paper."""
    g, s = design, scenario
    r, eps, N = s.radius, s.epsilon, s.n_slaves
    b = g.B + g.sigma * g.D
    a = r * r - (r - eps) ** 2
    q_lhs = (r * r - (N - 1) * (r - eps) ** 2) * g.Q + a * r * r
    theta0 = swarm_theta(s.positions, s.tree, g.P, g.Q, r)
    s0 = s.velocities + g.sigma * theta0
    delta = (0.5 * float(np.sum(g.lambda2 / b * np.sum(s0 * s0, axis=1)))
             + s.f_bar ** 2 / (4.0 * g.rho * g.Gamma))
    p_needed = (a + g.Q) * g.Q * delta / ((a + g.Q) * r * r - (N - 1) * g.Q * (r - eps) ** 2)
    vp0 = potential_energy(s.tree.link_vectors(s.positions), g.P, g.Q, r)
    psi_max = g.P * r * r / g.Q
    lam_l = float(np.sort(np.linalg.eigvalsh(s.tree.laplacian))[1])
    p23 = g.rho * (r * r + g.Q) / (4.0 * lam_l) * float(np.max(b / (g.sigma * g.B)))
    return {
        '(4) Q': {'lhs': q_lhs, 'ok': bool(q_lhs > 0.0)},
        'Delta': {'recomputed': delta, 'designed': g.Delta,
                  'ok': bool(math.isclose(delta, g.Delta, rel_tol=1e-9, abs_tol=1e-12))},
        '(4) P': {'P': g.P, 'P_min_exclusive': p_needed, 'ok': bool(g.P > p_needed)},
        'Vp0 + Delta < psi_max': {'lhs': vp0 + delta, 'psi_max': psi_max,
                                  'ok': bool(vp0 + delta < psi_max)},
        '(23)': {'P': g.P, 'P_min': p23, 'ok': bool(g.P >= p23 * (1.0 - 1e-12))},
    }


def _scaled_supremum(quadratic: cert.Quadratic) -> float:
    """sup q / (|c| + |sup q - c|): the supremum relative to the size of its two parts (the
    constant and what the best velocity adds), so that rounding is ~1e-15 whatever the
    scale; +inf when q is unbounded."""
    sup = quadratic.supremum()
    if not math.isfinite(sup):
        return sup
    return sup / (abs(quadratic.c) + abs(sup - quadratic.c) + 1e-300)


def _sampled_checks(scenario: Scenario, design: Design, models: Sequence[Any],
                    configurations: Iterator[np.ndarray], count: int) -> dict[str, Any]:
    """The exact pointwise worst cases of (25), (19) and (18) at the given configurations."""
    worst25, worst19, worst18, where = -math.inf, -math.inf, math.inf, {}
    tree = scenario.tree
    for x in configurations:
        m25 = _scaled_supremum(cert.margin_quadratic(x, design, tree, models))
        m19 = _scaled_supremum(cert.mismatch_quadratic(x, design, tree, models))
        gap = cert.coriolis_bound_gap(x, design, tree, models)
        m18 = float(np.min(gap / (1.0 + np.abs(gap))))
        if m25 > worst25:
            worst25, where['(25)'] = m25, x
        if m19 > worst19:
            worst19, where['(19)'] = m19, x
        if m18 < worst18:
            worst18, where['(18)'] = m18, x
    return {
        '(25) sampled': {'worst_scaled_margin': worst25, 'configurations': count,
                         'ok': bool(worst25 <= TOLERANCE), 'at': where.get('(25)')},
        '(19) sampled': {'worst_scaled_residual': worst19, 'configurations': count,
                         'ok': bool(worst19 <= TOLERANCE), 'at': where.get('(19)')},
        '(18) sampled': {'smallest_scaled_gap': worst18, 'configurations': count,
                         'ok': bool(worst18 >= -TOLERANCE), 'at': where.get('(18)')}}


def certify(scenario: Scenario, design: Design, models: Sequence[Any] | None = None,
            samples: int = 64, seed: int = 0, budget: int = safe_set.BUDGET,
            search: int = 256, mujoco: bool = True) -> dict[str, Any]:
    """Every check of the module docstring; ``ok`` is True when every entry of
    ``conditions`` is ``proven`` and no model check is violated. ``models`` default to the
    scenario's (the truth the design must cover).

    ``conditions``: a list of ``{name, status, method}`` with status ``proven`` (the method
    names the proof), ``violated`` (``at`` holds the counterexample configuration) or
    ``sampled`` (not proven within ``budget`` boxes, no counterexample among the sampled
    configurations). The sampled checks (``checks``) run first, as a pre-check; when a proof
    fails, ``search`` more configurations are sampled for a counterexample."""
    import time
    start = time.monotonic()
    models = list(models or scenario.slave_models)
    checks: dict[str, dict[str, Any]] = {}
    lam1, lam2, c = model_bounds(models)
    checks['P.1, P.3 bounds'] = {
        'ok': bool(np.all(design.lambda1 <= lam1) and np.all(design.lambda2 >= lam2)
                   and np.all(design.c >= c)),
        'model_lambda1': lam1, 'model_lambda2': lam2, 'model_c': c}
    dbar = corrected_damping_margin(scenario, design)
    checks['(22) Dbar >= 0'] = {'Dbar': dbar, 'ok': bool(np.all(dbar >= -1e-12 * design.D))}
    checks.update(proposition1_chain(scenario, design))
    count = samples + 2
    checks.update(_sampled_checks(scenario, design, models,
                                  sample_configurations(scenario, samples, seed), count))
    conditions = _proven_conditions(scenario, design, models, checks, budget, search, seed)
    model = safe_set.model_checks(scenario, models) if mujoco else None
    model_list = []
    if model is not None:
        model_list = [
            {'name': "the proof's M(x), C(x, v) v = MuJoCo's", 'status':
             'sampled' if model['ok_own'] else 'violated',
             'method': f"mj_fullM and qfrc_bias at {model['samples']} random states, largest "
                       f"relative difference {model['own_vs_mujoco']:.2g} (limit 1e-9)"
                       + (f"; slaves {model['own_unchecked_slaves']}: no dynamics of the "
                          "proof's own to compare" if 'own_unchecked_slaves' in model else ''),
             'at': None if model['ok_own'] else model['at'].get('own')},
            {'name': "the slave models' M(x), C(x, v) v = MuJoCo's", 'status':
             'sampled' if model['ok_model'] else 'violated',
             'method': f"mj_fullM and qfrc_bias at {model['samples']} random states, largest "
                       f"relative difference {model['model_vs_mujoco']:.2g} (limit 1e-9)",
             'at': None if model['ok_model'] else model['at'].get('model')}]
    failed = [k['name'] for k in conditions if k['status'] != 'proven']
    failed += [k['name'] for k in model_list if k['status'] == 'violated']
    verdict = 'CERTIFIED' if not failed else (
        'VIOLATED' if any(k['status'] == 'violated' for k in conditions + model_list)
        else 'NOT PROVEN')
    return {'ok': not failed, 'failed': failed, 'verdict': verdict, 'conditions': conditions,
            'model_checks': model_list, 'checks': checks,
            'seconds': time.monotonic() - start,
            'sampling': f'x(0), 0.05 x(0) and {samples} random configurations: slave 1 over '
                        f'the circle, links in random directions up to {REACH} r (every '
                        f'fourth at {REACH} r)'}


def _condition(name: str, status: str, method: str, at: Any = None, **extra: Any
               ) -> dict[str, Any]:
    out = {'name': name, 'status': status, 'method': method}
    if at is not None:
        out['at'] = at
    out.update(extra)
    return out


def _proven_conditions(scenario: Scenario, design: Design, models: Sequence[Any],
                       checks: dict[str, dict[str, Any]], budget: int, search: int,
                       seed: int) -> list[dict[str, Any]]:
    """The conditions of the proof over the safe set (``safe_set``), each proven, violated
    (with a configuration) or only sampled."""
    gains = design.gains()
    lam2 = np.asarray(design.lambda2, dtype=float)
    c = np.asarray(design.c, dtype=float)
    lam1 = np.asarray(design.lambda1, dtype=float)
    out: list[dict[str, Any]] = []
    # P.1 and P.3 for the certificate's own dynamics of each slave
    # (each model declares what the certificate rebuilds its M and C from: ``safe_set``)
    p1_ok, p3_ok, p1_at, p3_at, boxes1, boxes3 = True, True, None, None, 0, 0
    kinds = [m.certificate_dynamics for m in models]
    unknown = [i + 1 for i, (kind, _) in enumerate(kinds) if kind not in safe_set.OWN_KINDS]
    for i, (kind, params) in enumerate(kinds):
        if kind == safe_set.POINT_MASS:
            mass = float(params)
            if not lam1[i] <= mass <= lam2[i]:
                p1_ok, p1_at = False, {'slave': i + 1, 'M': mass}
            if not c[i] >= 0.0:
                p3_ok, p3_at = False, {'slave': i + 1}
            continue
        if kind != safe_set.RIGID_PLANAR_CHAIN:  # no own dynamics: only sampled (below)
            p1_ok = p3_ok = False
            continue
        proof = safe_set.prove_arm_bounds(params, float(lam1[i]), float(lam2[i]),
                                          float(c[i]), budget)
        boxes1 += proof['P.1'].boxes
        boxes3 += proof['P.3'].boxes
        if not proof['P.1'].proven:
            p1_ok = False
            if proof['P.1'].counterexample is not None:
                p1_at = {'slave': i + 1, 'relative_joint_angles': proof['P.1'].counterexample}
        if not proof['P.3'].proven:
            p3_ok = False
            if proof['P.3'].counterexample is not None:
                p3_at = {'slave': i + 1, 'relative_joint_angles': proof['P.3'].counterexample}
    arms = any(kind != safe_set.POINT_MASS for kind, _ in kinds)
    how1 = (f'interval branch-and-bound over the torus of relative joint angles ({boxes1} '
            'boxes), Sylvester minors of M - lambda_1 I and lambda_2 I - M, the certificate\'s '
            'rigid-body M' if arms else 'exact: M = m I')
    how3 = (f'interval branch-and-bound of ||Gamma(q)||_F <= c ({boxes3} boxes), '
            'Cauchy-Schwarz' if arms else 'exact: C = 0')
    if unknown:
        note = (f'; slaves {unknown}: a model kind with no dynamics of the certificate\'s own '
                f'(known: {", ".join(safe_set.OWN_KINDS)}), not proven')
        how1, how3 = how1 + note, how3 + note
    out.append(_condition('P.1', 'proven' if p1_ok else ('violated' if p1_at else 'sampled'),
                          how1, p1_at))
    out.append(_condition('P.3', 'proven' if p3_ok else ('violated' if p3_at else 'sampled'),
                          how3, p3_at))
    # the closed-form chain
    b_1 = Interval(float(gains.B[0])) + Interval(gains.sigma) * float(gains.D[0])
    chain = safe_set.closed_form_chain(scenario, gains, design, lam2)
    for name, result in chain.items():
        verdict = 'proven' if result['ok'] else 'violated'
        out.append(_condition(name, verdict, 'recomputed from the paper in interval arithmetic '
                              '(outward rounding)',
                              **{k: v for k, v in result.items() if k not in ('ok', 'refuted')}))
    # (19) and (24) as the law computes Lambda_ij and K_i
    law = safe_set.prove_gain_law(gains, scenario.tree.degrees, lam2, c, b_1, budget)
    consistency = safe_set.law_consistency(
        list(sample_configurations(scenario, 8, seed + 7)), gains, scenario.tree)
    per = law['slaves']
    dbar_ok = any(k['name'] == '(22) Dbar >= 0' and k['status'] == 'proven' for k in out)
    ok19 = p1_ok and p3_ok and dbar_ok and all(s['proven19'] for s in per)
    ok24 = p1_ok and p3_ok and all(s['proven24'] and s['proven19'] for s in per) \
        and consistency <= 1e-12
    kappa = max((s.get('kappa', math.inf) for s in per), default=math.nan)
    boxes = sum(s.get('boxes19', 0) + s.get('boxes24', 0) for s in per)
    reasons = [f"slave {s['slave']}: {s['reason']}" for s in per if 'reason' in s]
    chain_ok = all(k['status'] == 'proven' for k in out if k['name'] in
                   ('(22) Dbar >= 0', '(23)', 'lambda_L'))
    ok18 = p3_ok
    ok25 = ok19 and ok24 and chain_ok
    sampled = {'(25)': checks['(25) sampled'], '(19)': checks['(19) sampled'],
               '(18)': checks['(18) sampled']}
    if not (ok18 and ok19 and ok25) and search > 0:
        more = _sampled_checks(scenario, design, models,
                               sample_configurations(scenario, search, seed + 1), search + 2)
        for key in sampled:
            if not more[f'{key} sampled']['ok']:
                sampled[key] = more[f'{key} sampled']
    total = checks['(25) sampled']['configurations'] + (search + 2 if search else 0)

    def status(key: str, proven: bool, method: str, note: str = '') -> dict[str, Any]:
        s = sampled[key]
        if not s['ok']:
            value = {k: v for k, v in s.items() if k not in ('ok', 'at', 'configurations')}
            return _condition(key, 'violated', 'counterexample among the sampled '
                              'configurations (exact worst case over velocities and forces)',
                              s['at'], **value)
        if proven:
            return _condition(key, 'proven', method)
        return _condition(key, 'sampled', f'not proven within budget ({note}), sampled '
                          f'{total} configurations without a counterexample')

    out.append(status('(18)', ok18, 'analytic from P.3 (Cauchy-Schwarz, then Young per link; '
                      'docs/design.md "The proof over the safe set")', 'P.3 not proven'))
    out.append(status('(19)', ok19, f'(19) with the damping of (22): analytic bound l_i from '
                      f'P.1, P.3; l_i <= {kappa:.3g} Lambda_ij by interval branch-and-bound on '
                      f'every |x_ij|^2 in [0, r^2] (the law\'s own code); (22) proven',
                      '; '.join(reasons) or 'l_i > Lambda_ij, or (22) not proven'))
    out.append(_condition('(24)', 'proven' if ok24 else 'sampled',
                          f'(24) with l_i for Lambda_ij: K_i = F(sum_j Lambda_ij) >= kappa_i '
                          f'sigma sum_j Lambda_ij + Gamma_i / b_1 + rho lambda_i2 / 2 >= sigma '
                          f'sum_j l_i + ... by interval branch-and-bound on the sum '
                          f'(the law\'s own code; swarm and per-slave K agree with it to '
                          f'{consistency:.1g})' if ok24 else
                          'not proven within budget: ' + ('; '.join(reasons) or
                                                          'the law\'s K_i falls below '
                                                          'sigma sum_j l_i + Gamma_i / b_1 + '
                                                          'rho lambda_i2 / 2')))
    out.append(status('(25)', ok25, f'(15) + (19\') + (20) + (24) + (22) + Lemma 1 + (23), each '
                      f'proven ({boxes} boxes for (19), (24))', 'a link of the chain is not '
                      'proven'))
    return out

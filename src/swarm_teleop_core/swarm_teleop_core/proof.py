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
from .design import Design
from .law import potential_energy, swarm_theta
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


def certify(scenario: Scenario, design: Design, models: Sequence[Any] | None = None,
            samples: int = 64, seed: int = 0) -> dict[str, Any]:
    """Every check of the module docstring; ``ok`` is True when all pass. ``models`` default
    to the scenario's (the truth the design must cover)."""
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
    worst25, worst19, worst18, where = -math.inf, -math.inf, math.inf, {}
    tree = scenario.tree
    for x in sample_configurations(scenario, samples, seed):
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
    count = samples + 2
    checks['(25) sampled'] = {'worst_scaled_margin': worst25, 'configurations': count,
                              'ok': bool(worst25 <= TOLERANCE), 'at': where.get('(25)')}
    checks['(19) sampled'] = {'worst_scaled_residual': worst19, 'configurations': count,
                              'ok': bool(worst19 <= TOLERANCE), 'at': where.get('(19)')}
    checks['(18) sampled'] = {'smallest_scaled_gap': worst18, 'configurations': count,
                              'ok': bool(worst18 >= -TOLERANCE), 'at': where.get('(18)')}
    failed = [name for name, check in checks.items() if not check['ok']]
    return {'ok': not failed, 'failed': failed, 'checks': checks,
            'sampling': f'x(0), 0.05 x(0) and {samples} random configurations: slave 1 over '
                        f'the circle, links in random directions up to {REACH} r (every '
                        f'fourth at {REACH} r)'}

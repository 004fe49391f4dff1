"""Checks shared by the design tests: every condition of Theorem 1 on a design, recomputed."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_teleop_core import law
from swarm_teleop_core.design import condition4_q, condition4_ratio

# The three picks of the project's gain-stiffness study (README, "Choosing the gains"): Q and
# P as measured there; max K_i(0) with the corrected K_1 (Gamma / b_1, not Gamma / b_1^2: row 3
# grows by 1000 / 35.9 - 1000 / 35.9^2 = 27.1, from about 1.8).
NOTE_PICKS = [
    ({'rho': 1, 'sigma': 0.1, 'eta': 1, 'gamma': 1, 'zeta': 1, 'Gamma': 10, 'B': 10,
      'q_fraction': 0.1}, 0.0303, 8.17, 5.62e3),
    ({'rho': 0.02, 'sigma': 0.01, 'eta': 10, 'gamma': 10, 'zeta': 10, 'Gamma': 100, 'B': 100,
      'q_fraction': 0.6}, 0.18, 1.97, 1.44),
    ({'rho': 0.03, 'sigma': 1, 'eta': 0.3, 'gamma': 0.3, 'zeta': 0.3, 'Gamma': 1000, 'B': 30,
      'q_fraction': 0.3}, 0.091, 0.033, 28.7),
]


def check_all_conditions(s, d, pick) -> None:
    """Steps 2-5 of Theorem 1 (with the corrected (22)) hold for design d of scenario s."""
    n, r, eps = s.n_slaves, s.radius, s.epsilon
    sigma, rho = d.sigma, d.rho
    # step 2: Dbar_k >= 0, as the proof of (21) needs it (README, "Errata to (22)"): slave k's
    # own terms over b_k, each neighbour i's charge on |xdot_k|^2 over b_i
    b = d.B + sigma * d.D
    for k in range(n):
        own = 2 * sigma * len(s.tree.neighbours[k]) * (d.eta[k] + d.gamma[k] + d.zeta[k])
        charged = sum(2 * sigma * (d.eta[i] + d.gamma[i]) / b[i] for i in s.tree.neighbours[k])
        assert d.D[k] - own - b[k] * charged >= -1e-9 * d.D[k]
    # step 3: first inequality of (4)
    assert condition4_q(d.Q, n, r, eps) > 0
    # step 4: (23)
    assert d.P >= rho * (r ** 2 + d.Q) / (4 * d.lambda_L) * np.max(b / (sigma * d.B)) * (1 - 1e-12)
    # step 4: (4) with Delta recomputed from s_i(0) = xdot_i(0) + sigma theta_i(0)
    th0 = law.swarm_theta(s.positions, s.tree, d.P, d.Q, r)
    s0 = law.sliding_surface(s.velocities, th0, sigma)
    delta = 0.5 * np.sum(d.lambda2 / b * np.sum(s0 * s0, axis=1)) + \
        s.f_bar ** 2 / (4 * rho * d.Gamma)
    assert delta == pytest.approx(d.Delta, rel=1e-9)
    assert d.P > condition4_ratio(d.Q, n, r, eps) * delta
    vp0 = law.potential_energy(s.tree.link_vectors(s.positions), d.P, d.Q, r)
    assert vp0 + delta < law.psi_max(d.P, d.Q, r)
    # step 5: (24) through (22) at x(0), slave by slave from local data only
    gains = d.gains()
    for i in range(n):
        nb = s.positions[list(s.tree.neighbours[i])]
        lam = law.mismatch_gain(s.positions[i] - nb, d.lambda2[i], d.c[i], d.eta[i],
                                d.gamma[i], d.zeta[i], d.P, d.Q, r).sum()
        cmd = law.slave_law(s.positions[i], s.velocities[i], nb, gains.slave(i))
        gamma_i = d.Gamma if i == 0 else 0.0
        kbar = cmd.K - sigma * lam - gamma_i / (d.B[0] + sigma * d.D[0])  # erratum: not ^2
        assert kbar >= 0.5 * rho * d.lambda2[i] - 1e-10 * max(1.0, cmd.K)

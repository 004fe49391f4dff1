"""Graph quantities and each equation of the law against hand-computed values and properties."""

from __future__ import annotations

from hypothesis import given, settings
import numpy as np
import pytest

from swarm_teleop_core import law
from swarm_teleop_core.graph import Tree, TreeError
from swarm_teleop_core.scenario import parse_scenario

from .strategies import tree_scenarios

# Values used below: P = 2, Q = 0.5, r = 1, x_ij = (0.5, 0): d^2 = 0.25, r^2 - d^2 + Q = 1.25.
P, Q, R = 2.0, 0.5, 1.0
X_IJ = np.array([0.5, 0.0])


def test_path_graph_laplacian_and_connectivity() -> None:
    tree = Tree(3, [(0, 1), (1, 2)])
    np.testing.assert_allclose(tree.laplacian, [[1, -1, 0], [-1, 2, -1], [0, -1, 1]])
    np.testing.assert_allclose(tree.incidence, [[1, 0], [-1, 1], [0, -1]])
    np.testing.assert_allclose(tree.edge_laplacian, [[2, -1], [-1, 2]])
    assert tree.algebraic_connectivity == pytest.approx(1.0)  # eigenvalues 0, 1, 3
    assert tree.max_edge_laplacian_eigenvalue == pytest.approx(3.0)
    assert tree.neighbours == ((1,), (0, 2), (1,))


def test_star_graph_connectivity_is_one() -> None:
    assert Tree(5, [(0, k) for k in range(1, 5)]).algebraic_connectivity == pytest.approx(1.0)


@pytest.mark.parametrize('edges, message', [
    ([(0, 1), (1, 0)], 'listed twice'), ([(0, 0)], 'self-loop'),
    ([(0, 1), (1, 2), (2, 0)], 'closes a cycle'), ([(0, 1)], 'disconnected parts'),
])
def test_tree_rejects_non_trees(edges, message) -> None:
    with pytest.raises(TreeError, match=message):
        Tree(3, edges)


@settings(max_examples=40, deadline=None)
@given(tree_scenarios())
def test_edge_laplacian_shares_nonzero_spectrum(data) -> None:
    """L.2: the nonzero eigenvalues of L_e are those of Lbar; L.1: lambda_L > 0."""
    tree = parse_scenario(data).tree
    lap = np.sort(np.linalg.eigvalsh(tree.laplacian))[1:]
    edge = np.sort(np.linalg.eigvalsh(tree.edge_laplacian))
    np.testing.assert_allclose(lap, edge, atol=1e-9)
    assert tree.algebraic_connectivity > 0


def test_psi_eq2() -> None:
    assert law.psi(X_IJ, P, Q, R) == pytest.approx(2 * 0.25 / 1.25)
    assert law.psi_max(P, Q, R) == pytest.approx(4.0)
    assert law.psi(np.array([1.0, 0.0]), P, Q, R) == pytest.approx(law.psi_max(P, Q, R))


def test_grad_psi_eq8_matches_numerical_gradient() -> None:
    a = 2 * P * (1 + Q) / 1.25 ** 2  # 3.84
    np.testing.assert_allclose(law.grad_psi(X_IJ, P, Q, R), [a * 0.5, 0.0])
    step = 1e-6
    num = [(law.psi(X_IJ + step * e, P, Q, R) - law.psi(X_IJ - step * e, P, Q, R)) / (2 * step)
           for e in np.eye(2)]
    np.testing.assert_allclose(law.grad_psi(X_IJ, P, Q, R), num, rtol=1e-6)


def test_potential_energy_eq3_counts_each_edge_once() -> None:
    links = np.array([[0.5, 0.0], [0.0, 0.5]])
    assert law.potential_energy(links, P, Q, R) == pytest.approx(2 * 0.4)


def test_theta_eq7_and_surface_eq6() -> None:
    x_i = np.zeros(2)
    neighbours = np.array([[-0.5, 0.0], [0.0, -0.5]])
    th = law.theta(x_i, neighbours, P, Q, R)
    np.testing.assert_allclose(th, [1.92, 1.92])
    np.testing.assert_allclose(law.sliding_surface(np.array([1.0, 0.0]), th, 0.5),
                               [1.96, 0.96])


def test_mismatch_gain_eq19_terms() -> None:
    # scale = (P (r^2 + Q))^2 = 9; den = 1.25; d^2 = 0.25
    t1 = 16 * 9 * 0.25 ** 2 / 1.25 ** 6
    t2 = 9 / 1.25 ** 4
    assert law.mismatch_gain(X_IJ, 1.0, 0.0, 1.0, 1.0, 1.0, P, Q, R) == pytest.approx(t1 + t2)
    t3 = 9 * 0.25 / (2 * 0.5 * 1.25 ** 4)
    assert law.mismatch_gain(X_IJ, 1.0, 1.0, 1.0, 1.0, 0.5, P, Q, R) == \
        pytest.approx(t1 + t2 + t3)
    # lambda_i2 enters squared in the first two terms, eta and gamma inversely
    assert law.mismatch_gain(X_IJ, 2.0, 0.0, 2.0, 1.0, 1.0, P, Q, R) == \
        pytest.approx(4 * (t1 / 2 + t2))


def test_coupling_gain_eq22_24() -> None:
    # Kbar_1 = K_1 - sigma sum Lambda - Gamma / b_1 (erratum; (22) prints Gamma / b_1^2)
    K = law.coupling_gain(np.array(3.0), sigma=0.5, rho=0.2, lambda2_i=np.array(2.0),
                          Gamma_i=np.array(4.0), b_1=2.0, K_margin=0.1)
    assert float(K) == pytest.approx(0.5 * 3.0 + 4.0 / 2.0 + 0.5 * 0.2 * 2.0 + 0.1)
    printed = law.coupling_gain(np.array(3.0), sigma=0.5, rho=0.2, lambda2_i=np.array(2.0),
                                Gamma_i=np.array(4.0), b_1=2.0, K_margin=0.1, printed_22=True)
    assert float(printed) == pytest.approx(0.5 * 3.0 + 4.0 / 4.0 + 0.5 * 0.2 * 2.0 + 0.1)


def test_control_eq13_and_remark1() -> None:
    s, xdot, th = np.array([1.0, 0.0]), np.array([0.5, 0.0]), np.array([1.0, 0.0])
    u = law.control(2.0, s, xdot, th, 3.0, 4.0)
    np.testing.assert_allclose(u, [-2.0 - 1.5 - 4.0, 0.0])
    # Remark 1: u = -(sigma K + B) theta - (K + D) xdot with s = xdot + sigma theta
    sigma, K, D, B = 0.7, 2.0, 3.0, 4.0
    s = law.sliding_surface(xdot, th, sigma)
    np.testing.assert_allclose(law.control(K, s, xdot, th, D, B),
                               -(sigma * K + B) * th - (K + D) * xdot)


def _gains(n: int, rng: np.random.Generator) -> law.SwarmGains:
    return law.SwarmGains(P=0.3, Q=0.2, r=1.0, sigma=0.8, rho=0.1,
                          lambda2=rng.uniform(0.5, 2, n), c=rng.uniform(0, 1, n),
                          eta=rng.uniform(0.1, 1, n), gamma=rng.uniform(0.1, 1, n),
                          zeta=rng.uniform(0.1, 1, n), B=rng.uniform(1, 5, n),
                          D=rng.uniform(1, 5, n), Gamma_i=np.r_[10.0, np.zeros(n - 1)],
                          b_1=3.0, K_margin=np.zeros(n))


@settings(max_examples=30, deadline=None)
@given(tree_scenarios(dims=(2, 3)))
def test_slave_law_equals_swarm_law(data) -> None:
    """The per-slave law (own state + neighbours only) equals the vectorised swarm law."""
    s = parse_scenario(data)
    rng = np.random.default_rng(0)
    gains = _gains(s.n_slaves, rng)
    gains = law.SwarmGains(**{**gains.__dict__, 'r': s.radius})
    v = rng.normal(size=s.positions.shape)
    u, K = law.swarm_law(s.positions, v, s.tree, gains)
    for i in range(s.n_slaves):
        nb = s.positions[list(s.tree.neighbours[i])]
        cmd = law.slave_law(s.positions[i], v[i], nb, gains.slave(i))
        np.testing.assert_allclose(cmd.force, u[i], rtol=1e-9, atol=1e-12)
        assert cmd.K == pytest.approx(K[i])


@settings(max_examples=60, deadline=None)
@given(tree_scenarios(dims=(2, 3)))
def test_lemma1_inequality_eq11(data) -> None:
    """sum_i theta_i^T theta_i >= 4 lambda_L P / (r^2 + Q) V_p on any tree with links < r."""
    s = parse_scenario(data)
    for P_, Q_ in ((0.05, 0.01), (1.0, 0.3), (10.0, 2.0)):
        th = law.swarm_theta(s.positions, s.tree, P_, Q_, s.radius)
        vp = law.potential_energy(s.tree.link_vectors(s.positions), P_, Q_, s.radius)
        lhs = float(np.sum(th * th))
        rhs = 4 * s.tree.algebraic_connectivity * P_ / (s.radius ** 2 + Q_) * vp
        assert lhs >= rhs * (1 - 1e-9) - 1e-15


def test_slave_law_without_neighbours_is_pure_damping() -> None:
    g = _gains(2, np.random.default_rng(1)).slave(1)
    cmd = law.slave_law(np.zeros(2), np.array([1.0, 0.0]), np.zeros((0, 2)), g)
    np.testing.assert_allclose(cmd.theta, 0.0)
    np.testing.assert_allclose(cmd.force, -(cmd.K + g.D) * np.array([1.0, 0.0]))

"""Theorem 1's conditions proven over the whole safe set, trusting nothing the design computed.

The safe set: every tree link shorter than r, every joint configuration of every arm, every
velocity and every operator force |f| <= f_bar. The proof (docs/design.md, "The proof over the
safe set") follows the paper's chain and splits it into low-dimensional pieces:

- P.1 and P.3 for the certificate's OWN rigid-body M(q) of each slave's links (point masses:
  M = m I, C = 0 exactly), by interval branch-and-bound over the torus of relative joint angles
  (``prove_arm_bounds``); that M and C(q, qdot) qdot equal MuJoCo's at sampled states is a
  separate model check (``model_checks``);
- (18) from P.3 and (19') (the certificate's per-link bound ``link_bound`` l_i(d^2) on what the
  mismatch needs, derived with the paper's velocity charges) from P.1 and P.3, both analytic
  (Cauchy-Schwarz and Young);
- (19) as the law computes Lambda_ij: l_i(d^2) <= kappa_i Lambda_ij(d^2), kappa_i <= 1, by
  interval branch-and-bound on d^2 in [0, r^2], evaluating the law module's own code;
- (24) as the law computes K_i: K_i = F(sum_j Lambda_ij) >= kappa_i sigma L + Gamma_i / b_1
  + rho lambda_i2 / 2 for every L the links can give, by branch-and-bound on L (the law's
  ``coupling_gain`` in interval arithmetic), so K_i >= sigma sum_j l_i + Gamma_i / b_1
  + rho lambda_i2 / 2;
- (22), (4), Delta, psi_max, V_p(0), (23) and lambda_L recomputed from the paper in interval
  arithmetic (``closed_form_chain``).

(25) is then (15) + (19') + (20) + (24) + (22) + Lemma 1 + (23), each proven.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from . import law
from .interval import Interval, interval_sum

BUDGET = 400_000  # boxes per branch-and-bound before giving up ("not proven")
TORUS_START = 64  # initial boxes per relative joint angle
# the proof charges this fraction of each velocity budget of (19): (22) then holds strictly for
# a design whose Dbar_k = 0 up to rounding, and l_i grows by 1 / CHARGE (docs/design.md)
CHARGE = 1.0 - 1e-9


@dataclass(frozen=True)
class Proof:
    """The outcome of one branch-and-bound: ``proven`` over every box, or the box it could not
    decide (``open_box``) or a point where the claim is false (``counterexample``)."""

    proven: bool
    boxes: int
    open_box: tuple[np.ndarray, np.ndarray] | None = None
    counterexample: np.ndarray | None = None


def branch_and_bound(lo: np.ndarray, hi: np.ndarray,
                     proves: Callable[[Interval], np.ndarray],
                     refutes: Callable[[np.ndarray], np.ndarray] | None = None,
                     budget: int = BUDGET, geometric: bool = False) -> Proof:
    """Prove ``proves(box)`` for every point of the boxes [lo, hi] (shape (m, k)), bisecting the
    widest side of each undecided box; ``refutes(points)`` (optional) is True at points where
    the claim is false. ``geometric`` bisects at sqrt(lo hi) (positive ranges of many
    decades)."""
    lo, hi = np.atleast_2d(lo).astype(float), np.atleast_2d(hi).astype(float)
    evaluated = 0
    while lo.shape[0]:
        evaluated += lo.shape[0]
        ok = np.asarray(proves(Interval(lo.T, hi.T)), dtype=bool)
        lo, hi = lo[~ok], hi[~ok]
        if not lo.shape[0]:
            return Proof(True, evaluated)
        if refutes is not None:
            bad = np.asarray(refutes(0.5 * (lo + hi)), dtype=bool)
            if np.any(bad):
                k = int(np.argmax(bad))
                return Proof(False, evaluated, counterexample=0.5 * (lo[k] + hi[k]))
        if evaluated + 2 * lo.shape[0] > budget:
            return Proof(False, evaluated, open_box=(lo[0], hi[0]))
        side = np.argmax(hi - lo, axis=1)
        rows = np.arange(lo.shape[0])
        a, b = lo[rows, side], hi[rows, side]
        cut = np.sqrt(a * b) if geometric and np.all(a > 0.0) else 0.5 * (a + b)
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[rows, side], right_lo[rows, side] = cut, cut
        lo, hi = np.concatenate([lo, right_lo]), np.concatenate([left_hi, hi])
    return Proof(True, evaluated)


# ---------------------------------------------------------------------------------------------
# The certificate's own dynamics of each slave, rebuilt from what its model declares
# (``certificate_dynamics``: a kind and physical parameters), never from the model's M and C

POINT_MASS = 'point_mass'  # parameters: m; M = m I, C = 0 exactly
RIGID_PLANAR_CHAIN = 'rigid_planar_chain'  # parameters: the links; ``ArmDynamics``
OWN_KINDS = (POINT_MASS, RIGID_PLANAR_CHAIN)


def own_dynamics(model: Any, dim: int) -> Any:
    """The certificate's own dynamics of a slave: a callable (x, v) -> (M(x), C(x, v) v)
    derived here from the model's declared kind and parameters (``OWN_KINDS``), or None for a
    kind this module cannot rebuild (its P.1 and P.3 are then only sampled)."""
    kind, params = model.certificate_dynamics
    if kind == POINT_MASS:
        mass = float(params)
        return lambda x, v: (mass * np.eye(dim), np.zeros(dim))
    if kind == RIGID_PLANAR_CHAIN:
        dyn = ArmDynamics.of(params)
        return lambda x, v: (dyn.mass_matrix(x),
                             np.einsum('kjm,j,m->k', dyn.christoffel(x), v, v))
    return None


@dataclass(frozen=True)
class ArmDynamics:
    """M(q) = const + sum_p Wc[:, :, p] cos(phi_a - phi_b) over the pairs p = (a > b), and
    dM/dq_m and the Christoffel symbols as sums of sin(phi_a - phi_b), for a chain of uniform
    rods (COM at l/2, inertia m l^2/12) on parallel hinges with armature, from
    M = sum_k m_k Jc_k^T Jc_k + (m_k l_k^2 / 12) w_k w_k^T + diag(armature), Jc_k the COM
    Jacobian, w_k the link's angular-velocity row ([i <= k])."""

    n: int
    pairs: tuple[tuple[int, int], ...]  # (a, b), a > b: phi_a - phi_b = q_{b+1} + .. + q_a
    const: np.ndarray  # (n, n)
    cos_coef: np.ndarray  # (n, n, P)
    gamma_coef: np.ndarray  # (n, n, n, P): Gamma_kjm = sum_p gamma_coef[k, j, m, p] sin_p

    @classmethod
    def of(cls, links: Sequence[Any]) -> 'ArmDynamics':
        n = len(links)
        m = np.array([float(k.mass) for k in links])
        length = np.array([float(k.length) for k in links])
        arm = np.array([float(getattr(k, 'armature', 0.0)) for k in links])
        pairs = tuple((a, b) for a in range(n) for b in range(a))
        W = np.zeros((n, n, n, n))  # W[i, j, a, b]: coefficient of cos(phi_a - phi_b) in M_ij
        const = np.diag(arm).astype(float)
        for k in range(n):
            lever = np.where(np.arange(n) < k, length, 0.0)
            lever[k] = 0.5 * length[k]  # COM of link k: sum_{a<k} l_a e_a + l_k / 2 e_k
            for i in range(k + 1):
                for j in range(k + 1):
                    for a in range(i, k + 1):
                        for b in range(j, k + 1):
                            W[i, j, a, b] += m[k] * lever[a] * lever[b]
                    const[i, j] += m[k] * length[k] ** 2 / 12.0  # rotation of link k
        for a in range(n):  # cos(0) = 1
            const += W[:, :, a, a]
        cos_coef = np.stack([W[:, :, a, b] + W[:, :, b, a] for a, b in pairs], axis=-1) \
            if pairs else np.zeros((n, n, 0))
        # d cos(phi_a - phi_b) / dq_m = -sin(phi_a - phi_b) ([m <= a] - [m <= b])
        dm = np.zeros((n, n, n, len(pairs)))
        for p, (a, b) in enumerate(pairs):
            for mm in range(n):
                delta = float(mm <= a) - float(mm <= b)
                dm[:, :, mm, p] = -cos_coef[:, :, p] * delta
        gamma = np.zeros((n, n, n, len(pairs)))
        for k in range(n):
            for j in range(n):
                for mm in range(n):
                    gamma[k, j, mm] = 0.5 * (dm[k, j, mm] + dm[k, mm, j] - dm[j, mm, k])
        return cls(n, pairs, const, cos_coef, gamma)

    def _angles(self, q_rel: Any) -> list[Any]:
        """phi_a - phi_b for every pair from q_1 .. q_{n-1} (index 0 of q_rel is joint 2)."""
        out = []
        for a, b in self.pairs:
            angle = q_rel[b]
            for mm in range(b + 1, a):
                angle = angle + q_rel[mm]
            out.append(angle)
        return out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) at points, q of shape (..., n)."""
        q = np.asarray(q, dtype=float)
        rel = np.moveaxis(q[..., 1:], -1, 0)
        cosines = np.stack([np.cos(t) for t in self._angles(rel)], axis=-1) if self.pairs \
            else np.zeros(q.shape[:-1] + (0,))
        return self.const + np.einsum('ijp,...p->...ij', self.cos_coef, cosines)

    def christoffel(self, q: np.ndarray) -> np.ndarray:
        """Gamma_kjm(q) at points, shape (..., n, n, n)."""
        q = np.asarray(q, dtype=float)
        rel = np.moveaxis(q[..., 1:], -1, 0)
        sines = np.stack([np.sin(t) for t in self._angles(rel)], axis=-1) if self.pairs \
            else np.zeros(q.shape[:-1] + (0,))
        return np.einsum('kjmp,...p->...kjm', self.gamma_coef, sines)

    def interval_parts(self, box: Interval) -> tuple[list[list[Interval]], list[Interval]]:
        """(M entries, the squared Frobenius norm pieces of Gamma) over boxes of the relative
        angles (box.lo of shape (n - 1, boxes))."""
        rel = [box[k] for k in range(self.n - 1)]
        angles = self._angles(rel)
        cos = [t.cos() for t in angles]
        sin = [t.sin() for t in angles]
        M = [[interval_sum([Interval(self.const[i, j])]
                           + [float(self.cos_coef[i, j, p]) * cos[p]
                              for p in range(len(cos)) if self.cos_coef[i, j, p] != 0.0])
              for j in range(self.n)] for i in range(self.n)]
        squares = []
        for k in range(self.n):
            for j in range(self.n):
                for mm in range(self.n):
                    terms = [float(self.gamma_coef[k, j, mm, p]) * sin[p]
                             for p in range(len(sin)) if self.gamma_coef[k, j, mm, p] != 0.0]
                    if terms:
                        squares.append(interval_sum(terms).square())
        return M, squares


def _leading_minors(A: list[list[Interval]]) -> list[Interval]:
    """Leading principal minors of a symmetric 1x1, 2x2 or 3x3 interval matrix."""
    n = len(A)
    minors = [A[0][0]]
    if n >= 2:
        minors.append(A[0][0] * A[1][1] - A[0][1].square())
    if n >= 3:
        minors.append(A[0][0] * (A[1][1] * A[2][2] - A[1][2].square())
                      - A[0][1] * (A[0][1] * A[2][2] - A[1][2] * A[0][2])
                      + A[0][2] * (A[0][1] * A[1][2] - A[1][1] * A[0][2]))
    if n > 3:
        raise ValueError('the interval P.1 proof handles arms of up to 3 joints')
    return minors


def _centred_p1(M: list[list[Interval]], lambda1: float, lambda2: float) -> np.ndarray:
    """P.1 on boxes by the centred form: M(q) = M_c + E with |E_ij| <= R_ij (the entries'
    midpoints and radii), so by Weyl every eigenvalue of M(q) is within ||R||_F of one of M_c;
    M_c's eigenvalues are computed by LAPACK (backward stable: error <= 100 n u ||M_c||_F)."""
    n = len(M)
    shape = np.broadcast_shapes(*(M[i][j].lo.shape for i in range(n) for j in range(n)))
    lo = np.stack([np.stack([np.broadcast_to(M[i][j].lo, shape) for j in range(n)], -1)
                   for i in range(n)], -2)
    hi = np.stack([np.stack([np.broadcast_to(M[i][j].hi, shape) for j in range(n)], -1)
                   for i in range(n)], -2)
    mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
    mid = 0.5 * (mid + np.swapaxes(mid, -1, -2))
    eig = np.linalg.eigvalsh(mid)
    spread = (np.sqrt(np.sum(rad * rad, axis=(-2, -1))) * (1.0 + 1e-12)
              + 100.0 * n * np.finfo(float).eps * np.sqrt(np.sum(mid * mid, axis=(-2, -1))))
    return (eig[:, 0] - spread > lambda1) & (eig[:, -1] + spread < lambda2)


def _shifted(M: list[list[Interval]], shift: float, sign: float) -> list[list[Interval]]:
    """sign (M - shift I): sign = +1 for M - lambda_1 I, -1 for lambda_2 I - M."""
    n = len(M)
    return [[(M[i][j] - shift) * sign if i == j else M[i][j] * sign for j in range(n)]
            for i in range(n)]


def prove_arm_bounds(links: Sequence[Any], lambda1: float, lambda2: float, c: float,
                     budget: int = BUDGET) -> dict[str, Any]:
    """P.1 (lambda1 I <= M(q) <= lambda2 I) and P.3 via ||Gamma(q)||_F <= c (so
    |C(q, y) z| <= c |y| |z| by Cauchy-Schwarz) for every q, over the (n-1)-torus of relative
    angles, for the certificate's own M of ``links``."""
    dyn = ArmDynamics.of(links)
    n = dyn.n
    if n == 1:
        m = float(dyn.const[0, 0])
        return {'P.1': Proof(lambda1 <= m <= lambda2, 1), 'P.3': Proof(c >= 0.0, 1),
                'dynamics': dyn}
    axis = np.linspace(-math.pi, math.pi, TORUS_START + 1)
    grids = np.meshgrid(*([np.arange(TORUS_START)] * (n - 1)), indexing='ij')
    idx = np.stack([g.ravel() for g in grids], axis=1)
    lo, hi = axis[idx], axis[idx + 1]

    def p1(box: Interval) -> np.ndarray:
        M, _ = dyn.interval_parts(box)
        ok = np.ones(box.lo.shape[1], dtype=bool)
        for shift, sign in ((lambda1, 1.0), (lambda2, -1.0)):
            for minor in _leading_minors(_shifted(M, shift, sign)):
                ok &= minor.certainly_positive()
        return ok | _centred_p1(M, lambda1, lambda2)

    def p1_false(points: np.ndarray) -> np.ndarray:
        q = np.concatenate([np.zeros((points.shape[0], 1)), points], axis=1)
        eig = np.linalg.eigvalsh(dyn.mass_matrix(q))
        return (eig[:, 0] < lambda1 * (1 - 1e-9)) | (eig[:, -1] > lambda2 * (1 + 1e-9))

    def p3(box: Interval) -> np.ndarray:
        _, squares = dyn.interval_parts(box)
        total = interval_sum(squares) if squares else Interval(np.zeros(box.lo.shape[1]))
        return total.certainly_le(c * c)

    def p3_false(points: np.ndarray) -> np.ndarray:
        """sup over unit y, z of |C(q, y) z| > c: a real counterexample to P.3."""
        q = np.concatenate([np.zeros((points.shape[0], 1)), points], axis=1)
        gam = dyn.christoffel(q)  # (m, k, j, mm)
        worst = np.zeros(points.shape[0])
        rng = np.random.default_rng(0)
        for y in rng.normal(size=(64, n)):
            y = y / np.linalg.norm(y)
            C = np.einsum('...kjm,m->...kj', gam, y)
            worst = np.maximum(worst, np.linalg.norm(C, 2, axis=(-2, -1)))
        return worst > c * (1 + 1e-9)

    return {'P.1': branch_and_bound(lo, hi, p1, p1_false, budget),
            'P.3': branch_and_bound(lo, hi, p3, p3_false, budget), 'dynamics': dyn}


# ---------------------------------------------------------------------------------------------
# (19') and (24) per slave, per link

def link_bound(d2: Any, lam2: Any, c: Any, eta: Any, gamma: Any, zeta: Any,
               P: Any, Q: Any, r: Any, charge: float = CHARGE) -> Any:
    """l_i(d^2): what one link of slave i needs in K_i / sigma, from the exact supremum over
    the velocities of s_i^T Delta_i minus the paper's charges 2 deg_i (eta_i + gamma_i +
    zeta_i) |xdot_i|^2 and 2 (eta_i + gamma_i) |xdot_j|^2, each times ``charge``
    (docs/design.md):
      l = [(lam2 ||J|| + c a d)^2 / (8 (eta + gamma + zeta)) + lam2^2 ||J||^2 / (8 (eta + gamma))]
          / charge,
    a = 2 P (r^2 + Q) / den^2, ||J|| = a + 8 P (r^2 + Q) d^2 / den^3, den = r^2 - d^2 + Q.
    Works on floats, arrays and ``Interval``s (then every constant is an interval too)."""
    if isinstance(d2, Interval):
        lam2, c, eta, gamma, zeta, P, Q, r = (Interval(float(v)) for v in
                                              (lam2, c, eta, gamma, zeta, P, Q, r))
        d = d2.sqrt()
    else:
        d = np.sqrt(d2)
    rq = r * r + Q
    den = r * r - d2 + Q
    a = 2.0 * P * rq / (den * den)
    jn = a + 8.0 * P * rq * d2 / (den * den * den)
    g = lam2 * jn + c * a * d
    return (g * g / (8.0 * (eta + gamma + zeta)) + (lam2 * lam2) * (jn * jn)
            / (8.0 * (eta + gamma))) / charge


def _law_lambda(d2: Any, gains: Any, i: int) -> Any:
    """Lambda_ij(d^2) as the law module computes it (its own code; intervals pass through)."""
    return law._mismatch_gain(d2, float(gains.lambda2[i]), float(gains.c[i]),
                              float(gains.eta[i]), float(gains.gamma[i]), float(gains.zeta[i]),
                              gains.P, gains.Q, gains.r)


def _law_gain(lam_sum: Any, gains: Any, i: int) -> Any:
    """K_i from sum_j Lambda_ij as the law module computes it."""
    return law.coupling_gain(lam_sum, gains.sigma, gains.rho, float(gains.lambda2[i]),
                             float(gains.Gamma_i[i]), gains.b_1, float(gains.K_margin[i]),
                             gains.printed_22)


def prove_gain_law(gains: Any, degrees: np.ndarray, lam2: np.ndarray, c: np.ndarray,
                   b_1: Interval, budget: int = BUDGET) -> dict[str, Any]:
    """Per slave: (19) as computed (l_i <= kappa_i Lambda_ij on d^2 in [0, r^2]) and (24)
    (F(L) >= kappa_i sigma L + Gamma_i / b_1 + rho lambda_i2 / 2 for L in
    [deg min Lambda, deg max Lambda]). ``lam2``, ``c``: the proven model bounds used in l_i."""
    r2 = gains.r * gains.r
    out: list[dict[str, Any]] = []
    for i, deg in enumerate(degrees):
        args = (float(lam2[i]), float(c[i]), float(gains.eta[i]), float(gains.gamma[i]),
                float(gains.zeta[i]), gains.P, gains.Q, gains.r)
        try:
            scan = np.linspace(0.0, r2, 4097)
            ratio = float(np.max(link_bound(scan, *args) / _law_lambda(scan, gains, i)))
            law_lam = _law_lambda(Interval(0.0, r2), gains, i)
            if not isinstance(law_lam, Interval):
                raise TypeError('the law did not evaluate in interval arithmetic')
        except (TypeError, ValueError, ZeroDivisionError) as exc:
            out.append({'slave': i + 1, 'proven19': False, 'proven24': False,
                        'reason': f'the law is not interval-evaluable ({exc})'})
            continue
        if not ratio < 1.0:
            out.append({'slave': i + 1, 'proven19': False, 'proven24': False, 'kappa': ratio,
                        'reason': f'l_i / Lambda_ij reaches {ratio:.4g} > 1 (scan)'})
            continue
        kappa = 0.5 * (1.0 + ratio)

        def link_ok(box: Interval) -> np.ndarray:
            lam = _law_lambda(box[0], gains, i)
            return (link_bound(box[0], *args)).certainly_le(kappa * lam)

        p19 = branch_and_bound(np.array([[0.0]]), np.array([[r2]]), link_ok, budget=budget)
        floor = (float(gains.Gamma_i[i]) / b_1
                 + 0.5 * Interval(gains.rho) * float(lam2[i]))
        L_lo = max(float(deg) * max(float(law_lam.lo), 0.0), 0.0)
        L_hi = float(deg) * float(law_lam.hi)

        def gain_ok(box: Interval) -> np.ndarray:
            K = _law_gain(box[0], gains, i)
            # (1 + 1e-12): the law runs in floats, a few dozen roundings of <= 1 ulp each
            need = (Interval(kappa) * gains.sigma * box[0] + floor) * (1.0 + 1e-12)
            return need.certainly_le(K)

        start_lo = max(L_lo, 1e-300)
        p24 = branch_and_bound(np.array([[0.0 if L_lo <= 0 else start_lo]]),
                               np.array([[L_hi]]), gain_ok, budget=budget,
                               geometric=L_lo > 0)
        out.append({'slave': i + 1, 'kappa': kappa, 'scan_ratio': ratio,
                    'proven19': p19.proven, 'boxes19': p19.boxes,
                    'proven24': p24.proven, 'boxes24': p24.boxes,
                    'L_range': [L_lo, L_hi]})
    return {'slaves': out}


def law_consistency(x_samples: Sequence[np.ndarray], gains: Any, tree: Any) -> float:
    """Largest relative difference, over sampled configurations, between K_i of the swarm
    functions and of each slave's own step (``slave_law``) and F(sum_j Lambda_ij(d^2)) as the
    proof evaluates it: the proof covers the functions the controller runs."""
    worst = 0.0
    for x in x_samples:
        K_swarm = law.swarm_coupling_gain(x, tree, gains)
        for i, nbrs in enumerate(tree.neighbours):
            d2 = np.array([float(np.sum((x[i] - x[j]) ** 2)) for j in nbrs])
            K_proof = float(_law_gain(float(np.sum(_law_lambda(d2, gains, i))), gains, i))
            K_slave = law.slave_law(x[i], np.zeros_like(x[i]), x[list(nbrs)],
                                    gains.slave(i)).K
            for K in (float(K_swarm[i]), K_slave):
                worst = max(worst, abs(K - K_proof) / max(abs(K_proof), 1e-300))
    return worst


# ---------------------------------------------------------------------------------------------
# the closed-form chain in interval arithmetic

def lambda_l_enclosure(laplacian: np.ndarray) -> Interval:
    """lambda_L (second smallest eigenvalue of the unweighted Laplacian), enclosed: LAPACK's
    symmetric eigensolver is backward stable (eigenvalues exact for L + E, ||E||_2 <=
    p(N) u ||L||_2), so by Weyl |computed - true| <= p(N) u ||L||_F; p(N) = 100 N here."""
    L = np.asarray(laplacian, dtype=float)
    value = float(np.sort(np.linalg.eigvalsh(L))[1])
    err = 100.0 * L.shape[0] * np.finfo(float).eps * float(np.linalg.norm(L))
    return Interval(value - err, value + err)


def closed_form_chain(scenario: Any, gains: Any, design: Any, lam2: np.ndarray
                      ) -> dict[str, dict[str, Any]]:
    """(22) Dbar_k >= 0 (corrected, with the charges times ``CHARGE``), (4) Q, Delta, (4) P,
    psi_max, V_p(0) + Delta < psi_max, lambda_L and (23), each recomputed from the paper in
    interval arithmetic from the gains the controller runs; the design's own Delta, psi_max,
    V_p(0) and lambda_L must match."""
    g = gains
    tree, N = scenario.tree, scenario.n_slaves
    r, eps, P, Q, sigma = Interval(g.r), Interval(scenario.epsilon), Interval(g.P), \
        Interval(g.Q), Interval(g.sigma)
    B, D = [Interval(float(v)) for v in g.B], [Interval(float(v)) for v in g.D]
    b = [B[k] + sigma * D[k] for k in range(N)]
    out: dict[str, dict[str, Any]] = {}
    dbar = []
    for k, nbrs in enumerate(tree.neighbours):
        need = 2.0 * sigma * len(nbrs) * (Interval(float(g.eta[k])) + float(g.gamma[k])
                                          + float(g.zeta[k]))
        for i in nbrs:
            need = need + 2.0 * sigma * b[k] * ((Interval(float(g.eta[i])) + float(g.gamma[i]))
                                                / b[i])
        dbar.append(D[k] - CHARGE * need)
    out['(22) Dbar >= 0'] = {'ok': all(bool(v.lo >= 0.0) for v in dbar),
                             'refuted': any(bool(v.hi < 0.0) for v in dbar),
                             'Dbar_lo': [float(v.lo) for v in dbar]}
    rr, re2 = r * r, (r - eps) * (r - eps)
    a = rr - re2
    q_lhs = (rr - (N - 1) * re2) * Q + a * rr
    out['(4) Q'] = {'ok': bool(q_lhs.lo > 0.0), 'refuted': bool(q_lhs.hi <= 0.0),
                    'lhs_lo': float(q_lhs.lo)}
    x0, v0 = scenario.positions, scenario.velocities
    kinetic = Interval(0.0)
    vp0 = Interval(0.0)
    rq = rr + Q
    theta = [[Interval(0.0)] * x0.shape[1] for _ in range(N)]
    for i, j in tree.edge_array:
        diff = [Interval(float(x0[i, m])) - float(x0[j, m]) for m in range(x0.shape[1])]
        d2 = interval_sum([t.square() for t in diff])
        den = rr - d2 + Q
        vp0 = vp0 + P * d2 / den
        weight = 2.0 * P * rq / den.square()
        for m in range(x0.shape[1]):
            theta[i][m] = theta[i][m] + weight * diff[m]
            theta[j][m] = theta[j][m] - weight * diff[m]
    for i in range(N):
        s2 = interval_sum([(float(v0[i, m]) + sigma * theta[i][m]).square()
                           for m in range(x0.shape[1])])
        kinetic = kinetic + float(lam2[i]) / b[i] * s2
    f_term = Interval(float(scenario.f_bar)).square() / (4.0 * Interval(g.rho) * g.Gamma_i[0])
    delta = 0.5 * kinetic + f_term
    out['Delta'] = {'ok': bool(_matches(design.Delta, delta)), 'refuted':
                    not _matches(design.Delta, delta, 1e-6),
                    'recomputed': [float(delta.lo), float(delta.hi)], 'design': design.Delta}
    k_ratio = (a + Q) * Q / ((a + Q) * rr - (N - 1) * Q * re2)
    p_needed = k_ratio * delta
    out['(4) P'] = {'ok': bool(p_needed.hi < g.P), 'refuted': bool(p_needed.lo >= g.P),
                    'P_min_exclusive': float(p_needed.hi), 'P': g.P}
    psi_max = P * rr / Q
    out['psi_max'] = {'ok': bool(_matches(design.psi_max, psi_max)),
                      'refuted': not _matches(design.psi_max, psi_max, 1e-6),
                      'recomputed': float(psi_max.mid), 'design': design.psi_max}
    lhs = vp0 + delta
    out['Vp0 + Delta < psi_max'] = {
        'ok': bool(lhs.hi < psi_max.lo) and bool(_matches(design.Vp0, vp0)),
        'refuted': bool(lhs.lo >= psi_max.hi) or not _matches(design.Vp0, vp0, 1e-6),
        'lhs': float(lhs.hi), 'psi_max': float(psi_max.lo)}
    lam_l = lambda_l_enclosure(tree.laplacian)
    out['lambda_L'] = {'ok': bool(_matches(design.lambda_L, lam_l, 1e-9)),
                       'refuted': not _matches(design.lambda_L, lam_l, 1e-6),
                       'recomputed': float(lam_l.mid), 'design': design.lambda_L}
    ratio = [b[i] / (sigma * B[i]) for i in range(N)]
    worst_hi = max(float(t.hi) for t in ratio)
    worst_lo = max(float(t.lo) for t in ratio)
    p23 = Interval(g.rho) * rq / (4.0 * lam_l)
    out['(23)'] = {'ok': bool((p23 * worst_hi).hi <= g.P),
                   'refuted': bool((p23 * worst_lo).lo > g.P),
                   'P_min': float((p23 * worst_hi).hi), 'P': g.P}
    return out


def _matches(value: Any, enclosure: Interval, rel: float = 1e-12) -> bool:
    """The design's float lies in the enclosure widened by ``rel`` relative."""
    if value is None or not math.isfinite(float(value)):
        return False
    v = float(value)
    scale = max(abs(float(enclosure.lo)), abs(float(enclosure.hi)), 1e-300)
    return bool(enclosure.lo - rel * scale <= v <= enclosure.hi + rel * scale)


# ---------------------------------------------------------------------------------------------
# model checks: the proof's M and C against MuJoCo, and the slave models against both

def model_checks(scenario: Any, models: Sequence[Any], samples: int = 32, seed: int = 0
                 ) -> dict[str, Any]:
    """M(x) against MuJoCo's ``mj_fullM`` and C(x, v) v against ``qfrc_bias`` (no gravity) at
    ``samples`` random states, for the certificate's own dynamics (``own_dynamics``: point
    masses M = m I, C = 0; ``ArmDynamics``) and for the slave models the design and the
    offline plant use. Returns the largest relative errors and ``ok`` (both below 1e-9);
    ``own_unchecked_slaves`` lists the slaves whose kind has no own dynamics (not compared:
    their P.1 and P.3 are only sampled, ``proof``)."""
    from .physics_mujoco import MujocoBackend
    dim = scenario.dim
    backend = MujocoBackend(np.full(len(models), np.nan), dim, 0.001, models)
    own = [own_dynamics(m, dim) for m in models]
    rng = np.random.default_rng(seed)
    err_own, err_model = 0.0, 0.0
    worst_at: dict[str, Any] = {}
    for k in range(samples):
        x = scenario.positions if k == 0 else rng.uniform(-math.pi, math.pi, (len(models), dim))
        v = rng.normal(size=(len(models), dim)) * 2.0
        backend.reset(x, v)
        M_mj, bias_mj = backend.mass_matrices(), backend.bias_forces()
        for i, model in enumerate(models):
            scale = 1.0 + float(np.max(np.abs(M_mj[i])))
            bscale = scale * (1.0 + float(np.dot(v[i], v[i])))
            if own[i] is not None:
                M_own, bias_own = own[i](x[i], v[i])
                e_own = max(float(np.max(np.abs(M_own - M_mj[i]))) / scale,
                            float(np.max(np.abs(bias_own - bias_mj[i]))) / bscale)
                if e_own > err_own:
                    err_own, worst_at['own'] = e_own, {'slave': i + 1, 'x': x[i], 'v': v[i]}
            M_mod = model.mass_matrix(x[i])
            bias_mod = np.einsum('kjm,j,m->k', model.christoffel(x[i]), v[i], v[i])
            e_mod = max(float(np.max(np.abs(M_mod - M_mj[i]))) / scale,
                        float(np.max(np.abs(bias_mod - bias_mj[i]))) / bscale)
            if e_mod > err_model:
                err_model, worst_at['model'] = e_mod, {'slave': i + 1, 'x': x[i], 'v': v[i]}
    unchecked = [i + 1 for i, dyn in enumerate(own) if dyn is None]
    out = {'own_vs_mujoco': err_own, 'model_vs_mujoco': err_model, 'samples': samples,
           'at': worst_at, 'ok_own': err_own <= 1e-9, 'ok_model': err_model <= 1e-9}
    if unchecked:  # no dynamics of the certificate's own for these slaves' model kinds
        out['own_unchecked_slaves'] = unchecked
    return out

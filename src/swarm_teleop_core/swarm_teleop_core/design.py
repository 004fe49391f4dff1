"""Theorem 1 gain design: D_i (step 2), Q (step 3), P (step 4) and the K_i(t) data (step 5)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import DesignError
from .graph import Tree
from .law import potential_energy, psi_max, swarm_coupling_gain, swarm_theta, SwarmGains
from .robot import RobotModel, model_bounds
from .scenario import Scenario, per_slave

DEFAULT_Q_FRACTION = 0.3
P_LOWER_MARGIN = 1.01  # P sits 1 % above the strict lower bound of (4)
P23_MARGIN = 1.0 + 1e-9  # and above (23)'s bound by more than its rounding (proof.certify)


@dataclass(frozen=True)
class HeuristicParameters:
    """Step 1 of Theorem 1: the parameters picked heuristically (per-slave arrays)."""

    rho: float
    sigma: float
    eta: np.ndarray
    gamma: np.ndarray
    zeta: np.ndarray
    Gamma: float
    B: np.ndarray
    Q: float | None = None
    P: float | None = None
    K_margin: np.ndarray | None = None
    D_extra: np.ndarray | None = None
    q_fraction: float = DEFAULT_Q_FRACTION

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], n_slaves: int) -> 'HeuristicParameters':
        """From the scenario's ``control.design`` mapping (scalars or per-slave lists)."""
        zeros = np.zeros(n_slaves)
        return cls(rho=float(values['rho']), sigma=float(values['sigma']),
                   eta=per_slave(values['eta'], n_slaves),
                   gamma=per_slave(values['gamma'], n_slaves),
                   zeta=per_slave(values['zeta'], n_slaves),
                   Gamma=float(values['Gamma']), B=per_slave(values['B'], n_slaves),
                   Q=_optional(values.get('Q')), P=_optional(values.get('P')),
                   K_margin=per_slave(values.get('K_margin', 0.0), n_slaves) + zeros,
                   D_extra=per_slave(values.get('D_extra', 0.0), n_slaves) + zeros,
                   q_fraction=float(values.get('q_fraction', DEFAULT_Q_FRACTION)))


def _optional(value: Any) -> float | None:
    return None if value is None else float(value)


class FrozenDict(dict):
    """A dict that refuses changes (the reports of a frozen ``Design``); still a dict for
    JSON, ``dict(...)`` copies and reading, and picklable."""

    def _refuse(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError('a design is frozen: make a new one (Design.replace)')

    __setitem__ = __delitem__ = _refuse
    clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenDict, (dict(self),))

    def __copy__(self) -> 'FrozenDict':
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> 'FrozenDict':
        return self


def freeze(value: Any) -> Any:
    """Dicts (recursively) as ``FrozenDict``, arrays as read-only copies; lists and scalars
    as they are."""
    if isinstance(value, FrozenDict):
        return value
    if isinstance(value, dict):
        return FrozenDict({k: freeze(v) for k, v in value.items()})
    if isinstance(value, np.ndarray):
        out = np.array(value)
        out.setflags(write=False)
        return out
    return value


ARRAY_FIELDS = ('eta', 'gamma', 'zeta', 'B', 'D', 'K_margin', 'lambda1', 'lambda2', 'c', 'K0')
REPORT_FIELDS = ('conditions', 'validation', 'search', 'following', 'made_for')


@dataclass(frozen=True)
class Design:
    """A complete design, frozen: the gains the nodes need (``gains()``, one immutable
    ``SwarmGains``; the fields rho .. K0) and beside them the reports of how it was made
    (``conditions`` of Theorem 1, ``validation``, ``search``, ``following``, ``made_for``), never
    changed once made: ``replace`` makes a changed copy. ``feasible`` is False with ``failure``
    naming the condition."""

    feasible: bool
    method: str
    rho: float
    sigma: float
    Gamma: float
    eta: np.ndarray
    gamma: np.ndarray
    zeta: np.ndarray
    B: np.ndarray
    D: np.ndarray
    K_margin: np.ndarray
    lambda1: np.ndarray
    lambda2: np.ndarray
    c: np.ndarray
    lambda_L: float
    r: float
    epsilon: float
    Q: float = math.nan
    P: float = math.nan
    psi_max: float = math.nan
    Vp0: float = math.nan
    Delta: float = math.nan
    K0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gain_form: str = 'corrected'
    relay_delay_steps: int = 0
    compute_delay_steps: float = 0  # periods; fractional for an input delay (plants)
    # intermittent lateness the design was validated for (realtime; validation.Lateness):
    # this fraction of the forces one period late, and every force late for this many seconds
    late_fraction_covered: float = 0.0
    late_burst_covered: float = 0.0
    conditions: dict[str, Any] = field(default_factory=dict)
    failure: str | None = None
    failed_condition: str | None = None
    period: float | None = None
    validation: dict[str, Any] | None = None
    search: dict[str, Any] | None = None
    following: dict[str, Any] | None = None  # following.following_figure (README "Following")
    forced: str | None = None  # why this design runs although it is not feasible (--force)
    # the scenario it was made for (design_cache.scenario_signature): radius, epsilon, tree,
    # masses; a node refuses the design for another scenario
    made_for: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        for name in ARRAY_FIELDS:
            object.__setattr__(self, name, freeze(np.asarray(getattr(self, name),
                                                             dtype=float)))
        for name in REPORT_FIELDS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, freeze(dict(value)))

    def replace(self, **changes: Any) -> 'Design':
        """A copy with ``changes`` (the way to change a frozen design)."""
        return dataclasses.replace(self, **changes)

    @property
    def covered_lateness_steps(self) -> int:
        """Periods a force may be late without leaving what the design was validated for."""
        intermittent = self.late_fraction_covered > 0 or self.late_burst_covered > 0
        return math.ceil(self.compute_delay_steps - 1e-9) + int(intermittent)

    @property
    def runnable(self) -> bool:
        """Feasible, or forced by the user with Theorem 1's gains available."""
        return self.feasible or (self.forced is not None and math.isfinite(self.P))

    def gains(self) -> SwarmGains:
        """The per-slave gains (13) and (22)/(24) need, as one immutable value (made once)."""
        if not self.runnable:
            raise DesignError(self.failed_condition or '?', self.failure or 'infeasible design')
        made = self.__dict__.get('_gains')
        if made is None:
            made = self._make_gains()
            object.__setattr__(self, '_gains', made)
        return made

    def _make_gains(self) -> SwarmGains:
        gamma_i = np.zeros_like(self.B)
        gamma_i[0] = self.Gamma
        return SwarmGains(P=self.P, Q=self.Q, r=self.r, sigma=self.sigma, rho=self.rho,
                          lambda2=self.lambda2, c=self.c, eta=self.eta, gamma=self.gamma,
                          zeta=self.zeta, B=self.B, D=self.D, Gamma_i=gamma_i,
                          b_1=float(self.B[0] + self.sigma * self.D[0]),
                          K_margin=self.K_margin, printed_22=self.gain_form == 'printed')

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (what ``design --json`` prints)."""
        return {f.name: jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'Design':
        """Inverse of :meth:`to_dict` (design files handed to nodes)."""
        arrays = ('eta', 'gamma', 'zeta', 'B', 'D', 'K_margin', 'lambda1', 'lambda2', 'c', 'K0')
        kwargs: dict[str, Any] = {k: (np.array(v, dtype=float) if k in arrays else v)
                                  for k, v in data.items() if k in cls.__dataclass_fields__}
        for key in ('Q', 'P', 'psi_max', 'Vp0', 'Delta'):
            if kwargs.get(key) is None:
                kwargs[key] = math.nan
        return cls(**kwargs)


def jsonable(value: Any) -> Any:
    """numpy values, arrays and non-finite floats (as None) made JSON-ready, recursively."""
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


GAIN_FORMS = ('corrected', 'printed')


def _damping_parts(tree: Tree, sigma: float, eta: np.ndarray, gamma: np.ndarray,
                   zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(own, charged): 2 sigma deg_k (eta_k + gamma_k + zeta_k), and for every slave k the
    neighbours' 2 sigma (eta_i + gamma_i) (the |xdot_k|^2 terms (19) charges to slave i)."""
    own = 2.0 * sigma * tree.degrees * (eta + gamma + zeta)
    return own, 2.0 * sigma * (np.asarray(eta, dtype=float) + gamma)


def _charged_per_b(tree: Tree, charged: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sum over i in N_k(0) of charged_i / b_i, for every slave k."""
    e = tree.edge_array
    w = charged / b
    return (np.bincount(e[:, 0], weights=w[e[:, 1]], minlength=tree.n_nodes)
            + np.bincount(e[:, 1], weights=w[e[:, 0]], minlength=tree.n_nodes))


def damping_margin(tree: Tree, sigma: float, eta: np.ndarray, gamma: np.ndarray,
                   zeta: np.ndarray, B: np.ndarray, D: np.ndarray,
                   gain_form: str = 'corrected') -> np.ndarray:
    """Dbar_k of (22) for given D_k; the proof needs Dbar_k >= 0.

    Corrected (erratum): (19) charges slave i's bound on neighbour k's velocity,
    2 sigma (eta_i + gamma_i) |xdot_k|^2, with weight sigma / b_i in (15). Collected under k
    (weight 1 / b_k) it is 2 sigma b_k (eta_i + gamma_i) / b_i, so
    Dbar_k = D_k - 2 sigma deg_k (eta_k + gamma_k + zeta_k)
             - 2 sigma b_k sum_{i in N_k(0)} (eta_i + gamma_i) / b_i,  b_k = B_k + sigma D_k.
    The printed (22) takes b_i = b_k: D_k - 2 sigma sum_j (eta_k+gamma_k+zeta_k+eta_j+gamma_j).
    """
    D = np.asarray(D, dtype=float)
    own, charged = _damping_parts(tree, sigma, eta, gamma, zeta)
    if gain_form == 'printed':
        return D - own - _charged_per_b(tree, charged, np.ones_like(D))
    b = B + sigma * D
    return D - own - b * _charged_per_b(tree, charged, b)


def damping_gains(tree: Tree, sigma: float, eta: np.ndarray, gamma: np.ndarray,
                  zeta: np.ndarray, B: np.ndarray, D_extra: np.ndarray | None = None,
                  gain_form: str = 'corrected') -> np.ndarray:
    """Step 2: D_k with Dbar_k = D_extra_k >= 0 (``damping_margin``), all conditions tight.

    D_k appears on both sides through b_k = B_k + sigma D_k, but in y_k = 1 / b_k the
    corrected condition is linear: with a_k = 2 sigma deg_k (eta_k + gamma_k + zeta_k)
    + D_extra_k and c_i = 2 sigma (eta_i + gamma_i),
        (B_k / sigma + a_k) y_k + sum_{i in N_k(0)} c_i y_i <= 1 / sigma.
    Small y (large D) always satisfies it. The tight solution (every row an equality) is used
    when it is positive; otherwise the feasible y that keeps every y_k the largest common
    fraction of its upper bound 1 / (B_k + sigma a_k) (a linear programme).
    """
    n = tree.n_nodes
    extra = np.zeros(n) if D_extra is None else np.asarray(D_extra, dtype=float)
    own, charged = _damping_parts(tree, sigma, eta, gamma, zeta)
    if gain_form == 'printed':
        return own + _charged_per_b(tree, charged, np.ones(n)) + extra
    B = np.asarray(B, dtype=float)
    a = own + extra
    e = tree.edge_array
    M = np.diag(B / sigma + a)
    M[e[:, 0], e[:, 1]] = charged[e[:, 1]]
    M[e[:, 1], e[:, 0]] = charged[e[:, 0]]
    rhs = np.full(n, 1.0 / sigma)
    y = np.linalg.solve(M, rhs)
    if not np.all(y > 0.0):
        y = _balanced_damping_inverse(M, rhs, 1.0 / (B + sigma * a))
    D = np.maximum((1.0 / y - B) / sigma, a)
    # the rows are tight up to rounding: nudge D up until Dbar_k >= D_extra_k holds exactly
    for _ in range(8):
        short = damping_margin(tree, sigma, eta, gamma, zeta, B, D) - extra
        if np.all(short >= 0.0):
            return D
        D = D + np.where(short < 0.0, -short + 1e-15 * D, 0.0) * 2.0
    raise DesignError('(22)', 'the damping gains could not be made to meet Dbar_i >= 0')


def _balanced_damping_inverse(M: np.ndarray, rhs: np.ndarray, upper: np.ndarray
                              ) -> np.ndarray:
    """max tau over (y, tau) with M y <= rhs, tau upper <= y <= upper (every y_k > 0)."""
    from scipy.optimize import linprog
    n = len(upper)
    cost = np.r_[np.zeros(n), -1.0]
    a_ub = np.vstack([np.hstack([M, np.zeros((n, 1))]),
                      np.hstack([-np.eye(n), upper[:, None]])])
    b_ub = np.r_[rhs, np.zeros(n)]
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub,
                     bounds=[(0.0, hi) for hi in upper] + [(0.0, 1.0)], method='highs')
    if not result.success or not result.x[-1] > 0.0:
        raise DesignError('(22)', 'no damping D_i makes every Dbar_i >= 0 (numerically); '
                          'lower sigma, eta or gamma, or raise B')
    return result.x[:n]


def q_upper_bound(n_slaves: int, r: float, epsilon: float) -> float:
    """Largest Q allowed by the first inequality of (4); ``inf`` when every Q > 0 works.

    [r^2 - (N-1)(r-eps)^2] Q + [r^2 - (r-eps)^2] r^2 > 0.
    """
    slope = r * r - (n_slaves - 1) * (r - epsilon) ** 2
    offset = (r * r - (r - epsilon) ** 2) * r * r
    return math.inf if slope >= 0.0 else offset / -slope


def condition4_q(Q: float, n_slaves: int, r: float, epsilon: float) -> float:
    """Left side of the first inequality of (4) (must be > 0)."""
    return ((r * r - (n_slaves - 1) * (r - epsilon) ** 2) * Q
            + (r * r - (r - epsilon) ** 2) * r * r)


def condition4_ratio(Q: float, n_slaves: int, r: float, epsilon: float) -> float:
    """k(Q) with the second inequality of (4) written P > k(Q) Delta."""
    a = r * r - (r - epsilon) ** 2
    return (a + Q) * Q / ((a + Q) * r * r - (n_slaves - 1) * Q * (r - epsilon) ** 2)


def delta_coefficients(velocities: np.ndarray, theta_per_P: np.ndarray, lambda2: np.ndarray,
                       b: np.ndarray, sigma: float, f_bar: float, rho: float, Gamma: float
                       ) -> tuple[float, float, float]:
    """Delta of Theorem 1 step 4 as alpha P^2 + beta P + gamma0.

    Delta = 1/2 sum_i lambda_i2 / (B_i + sigma D_i) ||s_i(0)||^2 + f_bar^2 / (4 rho Gamma) with
    s_i(0) = xdot_i(0) + sigma theta_i(0) (6) and theta_i(0) = P g_i ((7), (8)).
    """
    w = lambda2 / b
    g = theta_per_P
    alpha = 0.5 * sigma ** 2 * float(np.sum(w * np.einsum('ij,ij->i', g, g)))
    beta = sigma * float(np.sum(w * np.einsum('ij,ij->i', velocities, g)))
    gamma0 = (0.5 * float(np.sum(w * np.einsum('ij,ij->i', velocities, velocities)))
              + f_bar ** 2 / (4.0 * rho * Gamma))
    return alpha, beta, gamma0


def condition4_p_interval(k: float, alpha: float, beta: float, gamma0: float
                          ) -> tuple[float, float]:
    """Open interval of P with P > k (alpha P^2 + beta P + gamma0); (nan, nan) if empty."""
    qa, qb, qc = k * alpha, k * beta - 1.0, k * gamma0
    if qa <= 0.0:
        return (qc / -qb, math.inf) if qb < 0.0 else (math.nan, math.nan)
    disc = qb * qb - 4.0 * qa * qc
    if disc <= 0.0:
        return (math.nan, math.nan)
    root = math.sqrt(disc)
    hi = (-qb + root) / (2.0 * qa)
    lo = 2.0 * qc / (-qb + root) if -qb + root > 0.0 else (-qb - root) / (2.0 * qa)
    if hi <= 0.0:
        return (math.nan, math.nan)
    return (max(lo, 0.0), hi)


def condition23_p(rho: float, r: float, Q: float, lambda_L: float, B: np.ndarray,
                  D: np.ndarray, sigma: float) -> float:
    """Lower bound on P of (23)."""
    return rho * (r * r + Q) / (4.0 * lambda_L) * float(np.max((B + sigma * D) / (sigma * B)))


def theorem1_design(scenario: Scenario, params: HeuristicParameters,
                    models: Sequence[RobotModel] | None = None, method: str = 'explicit',
                    gain_form: str = 'corrected') -> Design:
    """Run steps 2-5 of Theorem 1 for the given heuristic parameters.

    ``gain_form='printed'`` uses (22) as printed (K_1 with Gamma / b_1^2, D_i regrouped as if
    every b_i were equal), for comparison only: its designs do not meet the proof's inequality.
    """
    if gain_form not in GAIN_FORMS:
        raise ValueError(f'gain_form must be one of {GAIN_FORMS}, got {gain_form!r}')
    tree, r, eps, n = scenario.tree, scenario.radius, scenario.epsilon, scenario.n_slaves
    lam1, lam2, c = model_bounds(models or scenario.slave_models)
    p = params
    # the design is built here and frozen once: ``kw`` its fields, ``conditions`` the checks
    kw: dict[str, Any] = dict(
        method=method, rho=p.rho, sigma=p.sigma, Gamma=p.Gamma, eta=p.eta, gamma=p.gamma,
        zeta=p.zeta, B=p.B, D=np.full(n, np.nan),
        K_margin=np.zeros(n) if p.K_margin is None else p.K_margin, lambda1=lam1,
        lambda2=lam2, c=c, lambda_L=tree.algebraic_connectivity, r=r, epsilon=eps,
        gain_form=gain_form)
    conditions: dict[str, Any] = {}
    try:
        D = damping_gains(tree, p.sigma, p.eta, p.gamma, p.zeta, p.B, p.D_extra, gain_form)
    except DesignError as exc:
        return _fail(kw, conditions, exc.condition, exc.reason)
    kw['D'] = D
    dbar = damping_margin(tree, p.sigma, p.eta, p.gamma, p.zeta, p.B, D, gain_form)
    conditions['(22) Dbar_i >= 0'] = {
        'Dbar': dbar, 'ok': bool(np.all(dbar >= -1e-12 * D)), 'form': gain_form}

    q_max = q_upper_bound(n, r, eps)
    Q = p.Q if p.Q is not None else p.q_fraction * (q_max if math.isfinite(q_max) else r * r)
    lhs_q = condition4_q(Q, n, r, eps)
    kw['Q'] = Q
    conditions['(4) Q'] = {'lhs': lhs_q, 'Q_max': q_max, 'ok': lhs_q > 0.0}
    if not lhs_q > 0.0:
        return _fail(kw, conditions, '(4)', f'Q = {Q:.6g} makes the first inequality '
                     f'{lhs_q:.6g} <= 0; Q must be below {q_max:.6g}')

    k = condition4_ratio(Q, n, r, eps)
    b = p.B + p.sigma * D
    theta_per_P = swarm_theta(scenario.positions, tree, 1.0, Q, r)
    alpha, beta, gamma0 = delta_coefficients(scenario.velocities, theta_per_P, lam2, b,
                                             p.sigma, scenario.f_bar, p.rho, p.Gamma)
    p_lo, p_hi = condition4_p_interval(k, alpha, beta, gamma0)
    p_23 = condition23_p(p.rho, r, Q, kw['lambda_L'], p.B, D, p.sigma)
    conditions['(4) P'] = {'P_min_exclusive': p_lo, 'P_max_exclusive': p_hi,
                           'k': k, 'Delta_coefficients': [alpha, beta, gamma0]}
    conditions['(23)'] = {'P_min': p_23}
    if math.isnan(p_lo):
        return _fail(kw, conditions, '(4)', f'no P satisfies P > k Delta(P) with Q = {Q:.6g}: '
                     f'the initial sliding energy grows as {k * alpha:.4g} P^2, too fast for '
                     f'the barrier; lower Q, sigma or raise B')
    if p.P is not None:
        P = p.P
        if P < p_23:
            return _fail(kw, conditions, '(23)', f'P = {P:.6g} is below the bound {p_23:.6g} '
                         f'(short by {p_23 - P:.4g})')
        if not p_lo < P < p_hi:
            return _fail(kw, conditions, '(4)', f'P = {P:.6g} is outside the admissible interval '
                         f'({p_lo:.6g}, {p_hi:.6g}) of condition (4)')
    else:
        P = max(p_23 * P23_MARGIN, p_lo * P_LOWER_MARGIN)
        if not P < p_hi:
            return _fail(kw, conditions, '(23)' if p_23 >= p_hi else '(4)',
                         f'(23) needs P >= {p_23:.6g} and (4) needs {p_lo:.6g} < P < '
                         f'{p_hi:.6g}: no P satisfies both (over by {P - p_hi:.4g})')
    kw['P'] = P
    kw['psi_max'] = psi_max(P, Q, r)
    kw['Vp0'] = potential_energy(tree.link_vectors(scenario.positions), P, Q, r)
    kw['Delta'] = alpha * P * P + beta * P + gamma0
    conditions['(4) P']['ok'] = bool(p_lo < P < p_hi)
    conditions['(23)']['ok'] = bool(P >= p_23)
    bound = kw['Vp0'] + kw['Delta']
    bound_ok = bound < kw['psi_max']
    conditions['Vp0 + Delta < psi_max'] = {'lhs': bound, 'psi_max': kw['psi_max'],
                                           'ok': bound_ok}
    if not bound_ok:
        return _fail(kw, conditions, 'Proposition 1', f'V_p(0) + Delta = {bound:.6g}'
                     f' is not below psi_max = {kw["psi_max"]:.6g}')
    gains_only = Design(feasible=True, **kw)  # the gains (22)/(24) read, before K_i(0)
    conditions['ISS (Corollary 1)'] = iss_constants(gains_only, tree)
    K0 = swarm_coupling_gain(scenario.positions, tree, gains_only.gains())
    excess = kbar(gains_only, scenario.positions, tree, K0) - 0.5 * p.rho * lam2
    conditions['(24) at t=0'] = {'Kbar_minus_bound': excess,
                                 'ok': bool(np.all(excess >= -1e-12))}
    return Design(feasible=True, K0=K0, conditions=conditions, **kw)


def iss_constants(design: Design, tree: Tree) -> dict[str, float]:
    """kappa_1 of (31) (uses lambda_i1) and kappa_2 of (34) (uses lambda_2 = max lambda_i2):
    |phi|^2 <= kappa_1 V and V <= kappa_2 |phi|^2 (Corollary 1)."""
    g = design
    b = g.B + g.sigma * g.D
    lam_bar = tree.max_edge_laplacian_eigenvalue
    rq = g.r * g.r + g.Q
    kappa1 = max(float(np.max(4.0 * b / g.lambda1)),
                 8.0 * g.sigma ** 2 * lam_bar * g.P / rq) + rq / g.P
    lam2 = float(np.max(g.lambda2))
    kappa2 = max(lam2, 4.0 * g.sigma ** 2 * lam2 * lam_bar * g.P ** 2 / (rq * g.Q) + g.P / g.Q)
    return {'kappa1': kappa1, 'kappa2': kappa2, 'lambda_L_max': lam_bar}


def _fail(kw: dict[str, Any], conditions: dict[str, Any], condition: str, reason: str
          ) -> Design:
    return Design(feasible=False, conditions=conditions, failed_condition=condition,
                  failure=f'condition {condition}: {reason}', **kw)


def kbar(design: Design, positions: np.ndarray, tree: Tree, K: np.ndarray) -> np.ndarray:
    """Kbar_i(t) of (22) for given gains K_i at positions (used to check (24))."""
    gains = design.gains()
    k_min = swarm_coupling_gain(positions, tree, gains) - gains.K_margin
    return np.asarray(K) - (k_min - 0.5 * design.rho * design.lambda2)


def load_design_file(path: str) -> Design:
    """A design written by ``design --json`` (or the experiment runner)."""
    import json
    from pathlib import Path
    from .errors import ScenarioError
    try:
        data = json.loads(Path(path).read_text(encoding='utf-8'))
    except OSError as exc:
        raise ScenarioError(path, '', f'cannot read design file ({exc.strerror})') from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(path, '', f'invalid JSON at line {exc.lineno}: {exc.msg}') from None
    try:
        return Design.from_dict(data)
    except (TypeError, ValueError, KeyError) as exc:
        raise ScenarioError(path, '', f'not a design file ({exc})') from None

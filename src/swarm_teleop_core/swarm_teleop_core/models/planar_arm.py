"""Planar arms: n revolute joints about parallel vertical axes (horizontal plane, no gravity).

x = the joint angles q [rad]. Link k is a uniform slender rod (mass m_k, length l_k, centre of
mass at l_k / 2, inertia m_k l_k^2 / 12 about it) with an optional rotor inertia (armature) on
its joint. With phi_a = q_1 + ... + q_a the absolute angle of link a,

    M(q)_ij = sum_{a >= i, b >= j} H_ab cos(phi_a - phi_b) + sum_{k >= max(i, j)} I_k
              + armature_i [i = j],
    H_ab = sum_{k >= max(a, b)} m_k L_ka L_kb,  L_ka = l_a (a < k), l_k / 2 (a = k),

i.e. M = T (H o cos Phi) T^T + T diag(I) T^T + diag(armature) with T_ia = [a >= i]. M depends
only on q_2 .. q_n (differences of absolute angles), so its bounds are found by a sweep over the
(n-1)-torus with a Lipschitz margin (``certified_bounds``). C comes from the Christoffel
symbols of M, so P.2 (Mdot - 2C skew) holds exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import math
from typing import Any

import numpy as np

LINK_KEYS = {'mass': True, 'length': True, 'armature': False}
KEYS = {'links': True}  # scenario keys (required?) besides position, velocity and model
GRID = {2: 4096, 3: 384}  # sweep points per relative joint (n = 2: 1-D, n = 3: 2-D torus)


@dataclass(frozen=True)
class Link:
    """One link: a uniform rod with an optional reflected rotor inertia on its joint."""

    mass: float
    length: float
    armature: float = 0.0


@dataclass(frozen=True)
class PlanarArm:
    """A horizontal n-link arm in joint space (model ``planar_arm``)."""

    links: tuple[Link, ...]
    name: str = 'planar_arm'
    constant_inertia: bool = False
    unit: str = 'rad'  # joint space: x_i are joint angles, so r and link lengths are in rad
    _bounds: dict[str, Any] = field(default=None, repr=False, compare=False)  # type: ignore

    def __post_init__(self) -> None:
        object.__setattr__(self, '_bounds', certified_bounds(self.links))

    @property
    def dof(self) -> int:
        return len(self.links)

    @property
    def inertia_bounds(self) -> tuple[float, float]:
        return (self._bounds['lambda1'], self._bounds['lambda2'])

    @property
    def coriolis_bound(self) -> float:
        return self._bounds['c']

    port = 'joint_space'  # JointState states, relays and efforts (swarm_ros_common.ports)
    radius_allowance = 0.0  # its state is its configuration: no allowance on r
    is_point_mass = False  # M(q) depends on q: the general Euler-Lagrange paths
    rebuilt_from_mass = False  # its links are not a mass: the scenario keeps the model
    speed_limit = math.inf  # no actuator limit modelled

    @property
    def certificate_dynamics(self) -> tuple[str, Any]:
        """('rigid_planar_chain', links): the certificate derives its own M and C of a chain
        of uniform rods on parallel hinges (``safe_set.ArmDynamics``) from the links."""
        return ('rigid_planar_chain', self.links)

    @property
    def base_reach(self) -> float:
        """The sum of the link lengths: its base is fixed, its links sweep this far."""
        return self.reach()

    @property
    def stack_key(self) -> Any:
        """Arms with one number of joints are evaluated as one ``ArmStack``."""
        return ('planar_arm', self.dof)

    def stack(self, models: Any) -> 'ArmStack':
        """The ``ArmStack`` of ``models`` (planar arms with this number of joints)."""
        return ArmStack(list(models))

    def law_position(self, position: np.ndarray) -> np.ndarray:
        """The law's state from the scenario's ``position`` (the same)."""
        return np.asarray(position, dtype=float)

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        return _mass_matrix(_constants(self.links), np.asarray(x, dtype=float))

    def christoffel(self, x: np.ndarray) -> np.ndarray:
        return _christoffel(_constants(self.links), np.asarray(x, dtype=float))

    def mass_matrix_rate(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """dM/dt = sum_m dM/dq_m qdot_m."""
        dm = _mass_matrix_gradient(_constants(self.links), np.asarray(x, dtype=float))
        return np.einsum('...ijm,...m->...ij', dm, np.asarray(xdot, dtype=float))

    def acceleration(self, x: np.ndarray, xdot: np.ndarray, force: np.ndarray) -> np.ndarray:
        """xddot = M(x)^-1 (F - C(x, xdot) xdot) in closed form (``coriolis_terms``)."""
        x = np.asarray(x, dtype=float)
        shape = x.shape
        stack = _stack(self.links)
        n = len(self.links)
        flat = x.reshape(-1, n)
        count = flat.shape[0]
        if stack.H_pairs.shape[0] != count:
            stack = _stack(self.links, count)
        return stack.acceleration(flat, np.asarray(xdot, dtype=float).reshape(-1, n),
                                  np.asarray(force, dtype=float).reshape(-1, n)
                                  ).reshape(shape)

    def joint_names(self, index: int) -> list[str]:
        return [f's{index}_joint{k + 1}' for k in range(self.dof)]

    def mjcf_bodies(self, index: int, dim: int, base: np.ndarray) -> str:
        """A chain of bodies on hinge joints about z, explicit inertials (rod: m l^2 / 12 about
        the centre of mass, which sits at l / 2), armature on each joint, no contacts."""
        names = self.joint_names(index)
        close = ''
        xml = f'<body name="slave_{index}" pos="{float(base[0])!r} {float(base[1])!r} 0">'
        parent_length = 0.0
        for k, link in enumerate(self.links):
            inertia = link.mass * link.length ** 2 / 12.0
            if k:
                xml += f'<body name="slave_{index}_link{k + 1}" pos="{parent_length!r} 0 0">'
                close += '</body>'
            xml += (f'<joint name="{names[k]}" type="hinge" axis="0 0 1" pos="0 0 0" '
                    f'damping="0" armature="{link.armature!r}" frictionloss="0" '
                    f'limited="false"/>'
                    f'<inertial pos="{link.length / 2.0!r} 0 0" mass="{link.mass!r}" '
                    f'diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>'
                    f'<geom type="capsule" fromto="0 0 0 {link.length!r} 0 0" size="0.01" '
                    f'contype="0" conaffinity="0" mass="0"/>')
            parent_length = link.length
        return xml + close + '</body>'

    def reach(self) -> float:
        """Sum of the link lengths [m] (how far apart bases must be for arms never to touch)."""
        return float(sum(link.length for link in self.links))

    def describe(self) -> dict[str, Any]:
        return {'model': self.name,
                'links': [{'mass': k.mass, 'length': k.length, 'armature': k.armature}
                          for k in self.links],
                **self._bounds}


@functools.lru_cache(maxsize=64)
def _constants(links: tuple[Link, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(H, T, constant part T diag(I) T^T + diag(armature), Dm) of the module docstring;
    Dm[m, a, b] = T_ma - T_mb = d(phi_a - phi_b)/dq_m."""
    n = len(links)
    mass = np.array([k.mass for k in links])
    length = np.array([k.length for k in links])
    L = np.zeros((n, n))  # L[k, a] for a <= k
    for k in range(n):
        L[k, :k] = length[:k]
        L[k, k] = 0.5 * length[k]
    H = np.einsum('k,ka,kb->ab', mass, L, L)
    T = np.triu(np.ones((n, n)))
    rod = mass * length ** 2 / 12.0
    const = T @ np.diag(rod) @ T.T + np.diag([k.armature for k in links])
    Dm = T[:, :, None] - T[:, None, :]
    return H, T, const, Dm


def _relative(x: np.ndarray) -> np.ndarray:
    """Phi_ab = phi_a - phi_b, shape (..., n, n)."""
    phi = np.cumsum(x, axis=-1)
    return phi[..., :, None] - phi[..., None, :]


def _mass_matrix(consts: tuple, x: np.ndarray) -> np.ndarray:
    H, T, const, _ = consts
    return T @ (H * np.cos(_relative(x))) @ T.T + const


def _mass_matrix_gradient(consts: tuple, x: np.ndarray) -> np.ndarray:
    """dM_ij/dq_m, shape (..., n, n, n) (last axis m)."""
    H, T, _, Dm = consts
    return np.einsum('ia,jb,...ab,mab->...ijm', T, T, -H * np.sin(_relative(x)), Dm)


def _christoffel(consts: tuple, x: np.ndarray) -> np.ndarray:
    """Gamma_kjm = (dM_kj/dq_m + dM_km/dq_j - dM_jm/dq_k) / 2."""
    dm = _mass_matrix_gradient(consts, x)
    return 0.5 * (dm + np.swapaxes(dm, -1, -2) - np.moveaxis(dm, -1, -3))


def coriolis_terms(H: np.ndarray, T: np.ndarray, x: np.ndarray, xdot: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(M(q) - its constant part, C(q, qdot) qdot) without the Christoffel tensor.

    With W = -H o sin(Phi) (antisymmetric), dM/dq_m = T (W o Dm_m) T^T, and p = T^T qdot the
    absolute link rates, contracting Gamma_kjm qdot_j qdot_m of ``_christoffel`` gives
    C qdot = -T W (p o p): the centripetal terms of the links' absolute rates. ``H`` may be
    stacked per arm, shape (..., n, n)."""
    phi = np.cumsum(x, axis=-1)
    rel = phi[..., :, None] - phi[..., None, :]
    p = np.cumsum(xdot, axis=-1)
    moving = T @ (H * np.cos(rel)) @ T.T
    centripetal = (T @ ((H * np.sin(rel)) @ (p * p)[..., None]))[..., 0]
    return moving, centripetal


def solve_small(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """M^-1 b for stacks of small symmetric positive definite M (closed form for n = 2, 3;
    LAPACK otherwise): shapes (..., n, n) and (..., n)."""
    n = M.shape[-1]
    if n == 2:
        a, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
        det = a * d - c * c
        return np.stack([(d * b[..., 0] - c * b[..., 1]) / det,
                         (a * b[..., 1] - c * b[..., 0]) / det], axis=-1)
    if n == 3:
        a, b_, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
        d, e, f = M[..., 1, 1], M[..., 1, 2], M[..., 2, 2]
        A, B, C = d * f - e * e, c * e - b_ * f, b_ * e - c * d  # cofactors (symmetric M)
        E, F, G = a * f - c * c, b_ * c - a * e, a * d - b_ * b_
        det = a * A + b_ * B + c * C
        r0, r1, r2 = b[..., 0], b[..., 1], b[..., 2]
        return np.stack([A * r0 + B * r1 + C * r2, B * r0 + E * r1 + F * r2,
                         C * r0 + F * r1 + G * r2], axis=-1) / det[..., None]
    return np.linalg.solve(M, b[..., None])[..., 0]


@functools.lru_cache(maxsize=64)
def _stack(links: tuple[Link, ...], count: int = 1) -> 'ArmStack':
    """``count`` copies of one arm as an ``ArmStack`` (batched evaluations of one model)."""
    return ArmStack([PlanarArm(links)] * count)


class ArmStack:
    """Arms of one number of joints evaluated together (the offline plant of a swarm of
    different arms), as a few 2-D matrix products over the pairs a < b of links.

    M = K0 + sum_{a<b} H_ab cos(phi_a - phi_b) (T_a T_b^T + T_b T_a^T), K0 = T diag(H_aa) T^T
    + the constant part (T_a the a-th column of T), and C qdot = -T W (p o p) of
    ``coriolis_terms`` = sum_{a<b} H_ab sin(phi_a - phi_b) (p_b^2 T_a - p_a^2 T_b)."""

    def __init__(self, arms: list[PlanarArm]) -> None:
        consts = [_constants(arm.links) for arm in arms]
        n = arms[0].dof
        T = consts[0][1]
        pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
        self.n = n
        self.T = T
        self.H_pairs = np.array([[c[0][a, b] for a, b in pairs] for c in consts])
        self.K0 = np.stack([(T @ np.diag(np.diag(c[0])) @ T.T + c[2]).ravel()
                            for c in consts])
        self.G = np.array([(np.outer(T[:, a], T[:, b]) + np.outer(T[:, b], T[:, a])).ravel()
                           for a, b in pairs]).reshape(len(pairs), n * n)
        diff = np.zeros((n, len(pairs)))
        for k, (a, b) in enumerate(pairs):
            diff[a, k], diff[b, k] = 1.0, -1.0
        self.rel = T @ diff  # q -> phi_a - phi_b of every pair
        self.Ta, self.Tb = T[:, [a for a, _ in pairs]].T, T[:, [b for _, b in pairs]].T
        self.first = [a for a, _ in pairs]
        self.second = [b for _, b in pairs]

    def acceleration(self, x: np.ndarray, xdot: np.ndarray, force: np.ndarray) -> np.ndarray:
        """xddot = M^-1 (F - C qdot) of every arm of the stack, shape (N, n)."""
        rel = x @ self.rel
        hc, hs = self.H_pairs * np.cos(rel), self.H_pairs * np.sin(rel)
        M = (self.K0 + hc @ self.G).reshape(x.shape[0], self.n, self.n)
        p2 = np.square(xdot @ self.T)
        centripetal = (hs * p2[:, self.second]) @ self.Ta - (hs * p2[:, self.first]) @ self.Tb
        return solve_small(M, force - centripetal)


@functools.lru_cache(maxsize=64)
def certified_bounds(links: tuple[Link, ...]) -> dict[str, Any]:
    """lambda_1, lambda_2 (P.1) and c (P.3) over every joint configuration.

    M and Gamma depend only on q_2 .. q_n. They are evaluated on a uniform grid of the
    (n-1)-torus with spacing g; every configuration lies within g/2 of a grid point in each of
    its n - 1 relative angles. Entrywise |dM_ij/dq_m| <= Bm_ij = sum_{a>=i, b>=j} |H_ab|, so
    an eigenvalue of M moves by at most (n-1) g/2 ||Bm||_2 between a point and its grid point
    (Weyl; ||A||_2 <= || |A| ||_2 <= ||Bm||_2), and |d Gamma_kjm / dq_p| <= (Bm_kj + Bm_km
    + Bm_jm) / 2 =: Gb_kjm, so ||Gamma||_F moves by at most (n-1) g/2 ||Gb||_F. Then
    lambda_1 = max(min eig - margin, lambda_min(T diag(I) T^T + diag(armature))) (the second:
    the translational part of M is positive semidefinite), lambda_2 = max eig + margin, and
    c = max ||Gamma||_F + margin (|C(q, y) z| <= ||Gamma(q)||_F |y| |z| by Cauchy-Schwarz)."""
    n = len(links)
    consts = _constants(links)
    if n == 1:
        m = _mass_matrix(consts, np.zeros(1))[0, 0]
        return {'lambda1': float(m), 'lambda2': float(m), 'c': 0.0,
                'bounds': 'exact (one joint: M constant)'}
    points = GRID.get(n, max(16, int(round(1e5 ** (1.0 / (n - 1))))))
    g = 2.0 * math.pi / points
    axis = np.arange(points) * g
    grid = np.stack(np.meshgrid(*([axis] * (n - 1)), indexing='ij'), axis=-1).reshape(-1, n - 1)
    q = np.concatenate([np.zeros((grid.shape[0], 1)), grid], axis=1)
    eig = np.linalg.eigvalsh(_mass_matrix(consts, q))
    gamma_norm = np.sqrt(np.einsum('...kjm,...kjm->...', *(2 * [_christoffel(consts, q)])))
    H, T, _, _ = consts
    bm = T @ np.abs(H) @ T.T
    gb = 0.5 * (bm[:, :, None] + bm[:, None, :] + bm[None, :, :])
    step = (n - 1) * g / 2.0
    eig_margin = step * float(np.linalg.norm(bm, 2))
    c_margin = step * float(np.linalg.norm(gb))
    # a floor that holds everywhere: the translational part of M is positive semidefinite
    floor = float(np.linalg.eigvalsh(consts[2])[0])
    lam1 = max(float(eig[:, 0].min()) - eig_margin, floor)
    if not lam1 > 0.0:
        raise ValueError(f'the certified lower inertia bound {lam1:.6g} is not positive')
    return {'lambda1': lam1, 'lambda2': float(eig[:, -1].max()) + eig_margin,
            'c': float(gamma_norm.max()) + c_margin,
            'bounds': (f'sweep of q_2..q_{n} over the torus, {points} points per joint '
                       f'(spacing {g:.3g} rad), Lipschitz margins {eig_margin:.3g} on the '
                       f'eigenvalues and {c_margin:.3g} on c'),
            'sweep_min_eig': float(eig[:, 0].min()), 'sweep_max_eig': float(eig[:, -1].max()),
            'sweep_max_gamma_norm': float(gamma_norm.max())}


def parse(entry: dict[str, Any], dim: int, check: Any) -> PlanarArm | None:
    """A planar arm from its scenario entry (None if a problem was recorded)."""
    links = entry['links']
    if not isinstance(links, list):
        check.add('links', f'must be a list of {dim} links, got {type(links).__name__}')
        return None
    if len(links) != dim:
        check.add('links', f'a planar arm has one link per joint: expected {dim} links '
                  f'(dim: {dim}), got {len(links)}')
        return None
    parsed, ok = [], True
    for k, link in enumerate(links, start=1):
        where = f'links[{k}]'
        values = check.mapping(where, link, LINK_KEYS)
        mass = check.positive(f'{where}.mass', values['mass']) if 'mass' in values else None
        length = check.positive(f'{where}.length', values['length']) \
            if 'length' in values else None
        armature = check.non_negative(f'{where}.armature', values.get('armature', 0.0))
        if mass is None or length is None or armature is None:
            ok = False
        elif ok:
            parsed.append(Link(mass, length, armature))
    if not ok:
        return None
    try:
        return PlanarArm(tuple(parsed))
    except ValueError as exc:
        check.add('links', str(exc))
        return None

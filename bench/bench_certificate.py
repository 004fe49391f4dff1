"""The certificate before and after the proof over the safe set, in one run.

Per shipped scenario: the auto design (rho, sigma, P, Q, K_1(0), the bounds), the verdict of
the sampled check alone (``proof.certify``'s pre-check: x(0), 0.05 x(0) and 64 random
configurations; what ``--certify`` reported before) and of the proof (every condition
``proven``), the statuses of (25), (19), (18) and the time the proof takes. Then the mutants of
docs/design.md's mutation table on ``arms_2link`` and ``default``: sampled verdict against the
proof's. Then the hand-checked example: a configuration where the Lambda 16 -> 4 mutant
violates (25), with dV/dt + rho V - |f|^2 / (4 Gamma) at the worst velocity and force computed
from the plain time derivative (``certificate.certificate_margin``).
Writes bench/results/certificate.{json,md} and the generated blocks of docs/design.md
(``--docs``: only the docs, from the saved results; ``--example``: the example again, from
the saved arms_2link design).
Run: source install/setup.bash && .venv/bin/python bench/bench_certificate.py
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
from typing import Any, Iterator

import numpy as np

import _common  # noqa: F401  (import paths)
from _common import markdown, ROOT, save
from swarm_teleop_core import certificate as cert
from swarm_teleop_core import design as design_module
from swarm_teleop_core import law, proof
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.law import sliding_surface, swarm_theta
from swarm_teleop_core.models import planar_arm
from swarm_teleop_core.models.planar_arm import PlanarArm
from swarm_teleop_core.scenario import load_scenario

SCENARIOS = ('default', 'baseline_push', 'arms_2link', 'arms_3link')
SAMPLED = ('(25) sampled', '(19) sampled', '(18) sampled', 'P.1, P.3 bounds',
           '(22) Dbar >= 0', '(4) Q', 'Delta', '(4) P', 'Vp0 + Delta < psi_max', '(23)')


def _sampled_ok(report: dict[str, Any]) -> bool:
    """What ``--certify`` decided before: every sampled and closed-form check."""
    return all(report['checks'][k]['ok'] for k in SAMPLED)


@contextlib.contextmanager
def patched(obj: Any, name: str, value: Any) -> Iterator[None]:
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


def _pick(d: Any) -> HeuristicParameters:
    return HeuristicParameters(rho=d.rho, sigma=d.sigma, eta=d.eta, gamma=d.gamma,
                               zeta=d.zeta, Gamma=d.Gamma, B=d.B, Q=d.Q, K_margin=d.K_margin)


def _lambda_16_to_4(d2, lambda2_i, c_i, eta_i, gamma_i, zeta_i, P, Q, r):
    den = r * r - d2 + Q
    den4 = (den * den) ** 2
    scale = (P * (r * r + Q)) ** 2
    return (4.0 * lambda2_i ** 2 * scale * d2 ** 2 / (eta_i * den4 * den * den)
            + lambda2_i ** 2 * scale / (gamma_i * den4)
            + c_i ** 2 * scale * d2 / (2.0 * zeta_i * den4))


class _WrongBounds:
    def __init__(self, model: Any, lambdas: Any = None, c: Any = None) -> None:
        self.model, self.lambdas, self.c = model, lambdas, c

    @property
    def inertia_bounds(self) -> Any:
        return self.lambdas or self.model.inertia_bounds

    @property
    def coriolis_bound(self) -> Any:
        return self.model.coriolis_bound if self.c is None else self.c


def mutants(s: Any, d: Any) -> list[tuple[str, Any, Any]]:
    """(name, context manager, design) for each mutant applicable to this scenario."""
    out: list[tuple[str, Any, Any]] = []
    null = contextlib.nullcontext
    out.append(('Lambda_ij 16 -> 4 (gain law)',
                lambda: patched(law, '_mismatch_gain', _lambda_16_to_4), d))
    base = law.coupling_gain
    out.append(('(24) floor rho lambda_2 / 2 removed', lambda: patched(
        law, 'coupling_gain', lambda L, sg, rho, l2, *a, **k: base(L, sg, rho, l2, *a, **k)
        - 0.5 * rho * l2), d))
    out.append(('K_i sign', lambda: patched(law, 'coupling_gain',
                                            lambda *a, **k: -base(*a, **k)), d))
    out.append(('K_1 with Gamma / b_1^2 (printed)', null,
                dataclasses.replace(d, gain_form='printed')))
    with patched(design_module, 'psi_max', lambda P, Q, r: P * (r * r + Q) / Q):
        out.append(('psi_max with r^2 + Q', null, theorem1_design(s, _pick(d))))
    delta = design_module.delta_coefficients

    def without_force(*args):
        alpha, beta, gamma0 = delta(*args)
        return alpha, beta, gamma0 - args[5] ** 2 / (4.0 * args[6] * args[7])
    with patched(design_module, 'delta_coefficients', without_force):
        out.append(('Delta without f_bar^2 / (4 rho Gamma)', null, theorem1_design(s, _pick(d))))
    gains, margin = design_module.damping_gains, design_module.damping_margin
    with patched(design_module, 'damping_gains',
                 lambda *a, **k: gains(*a[:6], gain_form='printed')), \
            patched(design_module, 'damping_margin',
                    lambda *a, **k: margin(*a[:7], gain_form='printed')):
        out.append(('printed Dbar, used consistently', null, theorem1_design(s, _pick(d))))
    if not all(m.constant_inertia for m in s.slave_models):
        out.append(('lambda_2 := lambda_1', null, theorem1_design(
            s, _pick(d), [_WrongBounds(m, lambdas=(m.inertia_bounds[0],) * 2)
                          for m in s.slave_models])))
        out.append(('c := 0', null, theorem1_design(
            s, _pick(d), [_WrongBounds(m, c=0.0) for m in s.slave_models])))
        original = planar_arm._constants.__wrapped__

        def thirds(links):
            H, T, const, Dm = original(links)
            mass = np.array([k.mass for k in links])
            length = np.array([k.length for k in links])
            return H, T, const + T @ np.diag(mass * length ** 2 / 4.0) @ T.T, Dm
        out.append(('rod inertia m l^2 / 3 (arm model)',
                    lambda: patched(planar_arm, '_constants', thirds), d))

        def half_mdot(self, x):
            return 0.5 * planar_arm._mass_matrix_gradient(planar_arm._constants(self.links),
                                                          np.asarray(x, dtype=float))
        out.append(('C = Mdot / 2 (arm model)',
                    lambda: patched(PlanarArm, 'christoffel', half_mdot), d))
    return out


def example(s: Any, d: Any) -> dict[str, Any]:
    """The 16 -> 4 mutant's counterexample to (25) on this scenario, with the numbers."""
    with patched(law, '_mismatch_gain', _lambda_16_to_4):
        report = proof.certify(s, d, mujoco=False)
        entry = next(k for k in report['conditions'] if k['name'] == '(25)')
        x = np.asarray(entry['at'])
        q = cert.margin_quadratic(x, d, s.tree, s.slave_models)
        eig, vec = np.linalg.eigh(q.A)
        if eig[-1] >= 0.0:  # unbounded: far enough along the direction of positive curvature
            e, lam = vec[:, -1], float(eig[-1])
            be = float(q.b @ e)
            t = 2.0 * (abs(be) + np.sqrt(be * be + 4.0 * max(lam, 1e-300) * abs(q.c))) \
                / max(lam, 1e-300)
            s_star = t * e * (1.0 if be >= 0 else -1.0)
        else:
            s_star = -0.5 * np.linalg.solve(q.A, q.b)  # the worst sliding variables
        th = swarm_theta(x, s.tree, d.P, d.Q, d.r)
        v = (s_star.reshape(x.shape) - d.sigma * th)
        f = cert.worst_force(x, v, d, s.tree)
        margin_mutant = cert.certificate_margin(x, v, f, d, s.tree, s.slave_models)
        K_mutant = law.swarm_coupling_gain(x, s.tree, d.gains())
    margin_right = cert.certificate_margin(x, v, f, d, s.tree, s.slave_models)
    K_right = law.swarm_coupling_gain(x, s.tree, d.gains())
    s1 = sliding_surface(v[0], th[0], d.sigma)
    return {'scenario': s.name, 'x': x.tolist(), 'v': v.tolist(), 'f': f.tolist(),
            'link_over_r': (s.tree.link_lengths(x) / d.r).tolist(),
            'K_mutant': K_mutant.tolist(), 'K_right': K_right.tolist(),
            'margin_mutant': margin_mutant, 'margin_right': margin_right,
            'supremum_mutant': q.supremum(), 'largest_curvature': float(eig[-1]),
            's1': s1.tolist(),
            'f_norm': float(np.linalg.norm(f)), 'f_bar': s.f_bar}


def main() -> None:
    rows, mutation_rows = [], []
    designs = {}
    for name in SCENARIOS:
        s = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
        started = time.perf_counter()
        d = make_design(s)
        design_seconds = time.perf_counter() - started
        designs[name] = (s, d)
        report = proof.certify(s, d)
        status = {k['name']: k['status'] for k in report['conditions']}
        rows.append({'scenario': name, 'N x n': f'{s.n_slaves} x {s.dim}', 'rho': d.rho,
                     'sigma': d.sigma, 'P': d.P, 'Q': d.Q, 'K_1(0)': float(d.K0[0]),
                     'lambda_1 .. lambda_2': f'{d.lambda1.min():.3g} .. {d.lambda2.max():.3g}',
                     'c': f'{d.c.min():.3g} .. {d.c.max():.3g}',
                     'before: sampled': 'passes' if _sampled_ok(report) else 'fails',
                     'now': report['verdict'], '(25)': status['(25)'],
                     '(19)': status['(19)'], '(18)': status['(18)'],
                     'proof [s]': report['seconds'], 'design [s]': design_seconds})
    for name in ('arms_2link', 'default'):
        s, d = designs[name]
        for label, context, design in mutants(s, d):
            if not design.feasible:
                mutation_rows.append({'scenario': name, 'mutant': label,
                                      'before: sampled': 'design infeasible',
                                      'now': 'design infeasible', 'not proven': ''})
                continue
            with context():
                report = proof.certify(s, design)
            bad = [f"{k['name']} {k['status']}" for k in report['conditions']
                   + report['model_checks'] if k['status'] not in ('proven', 'sampled')
                   or (k['status'] == 'sampled' and k in report['conditions'])]
            mutation_rows.append({'scenario': name, 'mutant': label,
                                  'before: sampled': 'CERTIFIED' if _sampled_ok(report)
                                  else 'refused', 'now': report['verdict'],
                                  'not proven': ', '.join(bad)})
    ex = example(*designs['arms_2link'])
    (ROOT / 'bench' / 'results' / 'certificate_arms_2link_design.json').write_text(
        json.dumps(designs['arms_2link'][1].to_dict()))
    table = (markdown(list(rows[0]), [list(r.values()) for r in rows])
             + '\n\nMutants (each alone):\n\n'
             + markdown(list(mutation_rows[0]), [list(r.values()) for r in mutation_rows])
             + '\n\nThe Lambda 16 -> 4 counterexample (arms_2link):\n\n```\n'
             + '\n'.join(f'{k}: {v}' for k, v in ex.items()) + '\n```')
    save('certificate', rows + mutation_rows + [ex], table,
         'source install/setup.bash && .venv/bin/python bench/bench_certificate.py')


def _example_text(ex: dict[str, Any]) -> str:
    x = np.asarray(ex['x'])
    rows = '; '.join(f'x_{i + 1} = ({a:.4f}, {b:.4f})' for i, (a, b) in enumerate(x))
    links = ', '.join(f'{v:.3f}' for v in ex['link_over_r'])
    sup = ex['supremum_mutant']
    how = (f"the margin of (25) is a quadratic in the sliding variables that is unbounded "
           f"above (largest curvature {ex['largest_curvature']:.3g}); along that direction, "
           if sup is None or not np.isfinite(sup) else
           "at the worst velocity and force of the exact quadratic, ")
    return (f"At {rows} [rad] (tree links at {links} r), {how}the plain time derivative of "
            f"(14) (`certificate.certificate_margin`, Mdot from the model, not P.2) gives "
            f"dV/dt + rho V - |f|^2 / (4 Gamma) = {ex['margin_mutant']:+.4g} with the mutant "
            f"(K_1 = {ex['K_mutant'][0]:.4g}), against {ex['margin_right']:+.4g} with the right "
            f"law at the same state (K_1 = {ex['K_right'][0]:.4g}). (25) is claimed for every "
            f"f; this f has "
            f"|f| = {ex['f_norm']:.3g} (f_bar = {ex['f_bar']:g}). The state is in "
            f"`bench/results/certificate.json`.")


def write_docs() -> None:
    """Rewrite the generated blocks of docs/design.md from bench/results/certificate.json."""
    import json
    data = json.loads((ROOT / 'bench' / 'results' / 'certificate.json').read_text())
    rows = data['rows']
    shipped = [r for r in rows if 'N x n' in r]
    mutated = [r for r in rows if 'mutant' in r]
    ex = next(r for r in rows if 'margin_mutant' in r)
    blocks = {'shipped': markdown(list(shipped[0]), [list(r.values()) for r in shipped]),
              'mutants': markdown(list(mutated[0]), [list(r.values()) for r in mutated]),
              'example': _example_text(ex)}
    path = ROOT / 'docs' / 'design.md'
    text = path.read_text()
    for key, block in blocks.items():
        start = f'<!-- bench_certificate.py: {key} -->'
        head, rest = text.split(start, 1)
        _, tail = rest.split('<!-- end -->', 1)
        text = f'{head}{start}\n{block}\n<!-- end -->{tail}'
    path.write_text(text)


def redo_example() -> None:
    """The example again, from the saved arms_2link design (results file updated)."""
    from swarm_teleop_core.design import load_design_file
    s = load_scenario(ROOT / 'config' / 'scenarios' / 'arms_2link.yaml')
    d = load_design_file(str(ROOT / 'bench' / 'results' / 'certificate_arms_2link_design.json'))
    path = ROOT / 'bench' / 'results' / 'certificate.json'
    data = json.loads(path.read_text())
    data['rows'] = [r for r in data['rows'] if 'margin_mutant' not in r] + [example(s, d)]
    data['example_command'] = ('source install/setup.bash && .venv/bin/python '
                               'bench/bench_certificate.py --example')
    path.write_text(json.dumps(data, indent=1))
    md = ROOT / 'bench' / 'results' / 'certificate.md'
    head = md.read_text().split('The Lambda 16 -> 4 counterexample', 1)[0]
    ex = data['rows'][-1]
    md.write_text(head + 'The Lambda 16 -> 4 counterexample (arms_2link; `--example`):\n\n'
                  '```\n' + '\n'.join(f'{k}: {v}' for k, v in ex.items()) + '\n```\n')


if __name__ == '__main__':
    import sys
    if '--example' in sys.argv[1:]:
        redo_example()
    elif '--docs' not in sys.argv[1:]:
        main()
    write_docs()

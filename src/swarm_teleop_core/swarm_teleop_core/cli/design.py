"""``design SCENARIO.yaml [--period H] [--relay-delay D] [--realtime] [--input-delay P]
[--drive] [--budget S] [--no-cache] [--json]``: Theorem 1 design of a scenario, validated
for the sampled loop it will run in; kept in the design cache (``design_cache``), so the
same request later costs nothing."""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from ..anytime import DEFAULT_BUDGET
from ..autodesign import design_for
from ..design import Design, jsonable
from ..limits import check_speed_limits
from ..scenario import installed_config, load_scenario
from ..validation import realtime_timing
from .common import EXIT_USAGE, friendly_errors


def _fmt(values: np.ndarray) -> str:
    return '[' + ', '.join(f'{v:.4g}' for v in np.asarray(values)) + ']'


def _speed(value: float | None) -> str:
    return 'none (a link was lost)' if value is None or not math.isfinite(value) else \
        f'{value:.4g}'


def describe(design: Design) -> str:
    """Readable multi-line summary of a design."""
    lines = [f'design ({design.method}): {"FEASIBLE" if design.feasible else "INFEASIBLE"}']
    if design.failure:
        lines.append(f'  reason: {design.failure}')
    lines += [
        f'  heuristic  rho={design.rho:.4g} sigma={design.sigma:.4g} Gamma={design.Gamma:.4g}',
        f'             eta={_fmt(design.eta)} gamma={_fmt(design.gamma)} zeta={_fmt(design.zeta)}',
        f'             B={_fmt(design.B)}',
        f'  step 2     D={_fmt(design.D)}   (Dbar_i >= 0, eq. 22, {design.gain_form})',
        f'  step 3     Q={design.Q:.6g}   (condition 4)',
        f'  step 4     P={design.P:.6g}   (conditions 23 and 4)',
        f'  graph      lambda_L={design.lambda_L:.6g}',
        f'  slaves     lambda1={_fmt(design.lambda1)} lambda2={_fmt(design.lambda2)} '
        f'c={_fmt(design.c)}   (P.1, P.3)',
        f'  energy     V_p(0)={design.Vp0:.6g}  Delta={design.Delta:.6g}  '
        f'psi_max={design.psi_max:.6g}',
    ]
    iss = design.conditions.get('ISS (Corollary 1)')
    if iss:
        lines.append(f'  ISS        kappa_1={iss["kappa1"]:.6g} kappa_2={iss["kappa2"]:.6g}   '
                     '(31), (34)')
    if design.K0.size:
        lines.append(f'  step 5     K_i(0)={_fmt(design.K0)}   (eqs. 22/24, K_1 with Gamma / b_1'
                     f'{"^2 as printed" if design.gain_form == "printed" else ", erratum"})')
    v = design.validation
    if v:
        def num(key: str) -> float:
            value = v.get(key)
            return math.nan if value is None else float(value)
        lines.append(f'  sampled    h={num("period"):g} s: spectral radius '
                     f'{num("spectral_radius"):.6g}, links kept: {v.get("links_kept")}, '
                     f'max link {num("max_link_distance"):.4g} (margin {num("min_margin"):.4g}), '
                     f'swarm moved {num("centroid_displacement_along_f"):.4g} along f')
    fig = design.following
    if fig:
        lines.append(f'  following  follow speed {_speed(fig["follow_speed"])} m/s along the push '
                     f'(steady state {_speed(fig["steady_state_speed"])} m/s), guaranteed '
                     f'margin psi_max - V_p(0) - Delta = {fig["guaranteed_margin"]:.4g}')
    search = design.search or {}
    driven = search.get('driven_session')
    if driven:
        lines.append(f'  driven     designed for a driven session: a push along the first axis, '
                     f'settle {driven["settle_time"]:g} s (at rest within '
                     f'{driven["rest_within"]:g} s of letting go), whatever the scenario\'s '
                     'profile and duration')
    budget = search.get('budget')
    if budget:
        spent = budget.get('used', math.nan)
        lines.append(f'  search     {search.get("candidates", 0)} samples, '
                     f'{search.get("evaluations", 0)} predicted, '
                     f'{search.get("validation_runs", 0)} confirmed by nonlinear runs, '
                     f'{spent:.1f} s on {budget.get("workers", 1)} process(es)'
                     + (f' (budget {budget["seconds"]:g} s, ran out)'
                        if budget.get('exhausted') and budget.get('seconds') else ''))
    lines.append(f'  validated for period: '
                 f'{design.period if design.period is not None else "none"}, relays '
                 f'{design.relay_delay_steps} period(s) late, force applied '
                 f'{design.compute_delay_steps} period(s) after its state'
                 + (f', {design.late_fraction_covered:.0%} of the forces a period late and '
                    f'all of them for {design.late_burst_covered:g} s'
                    if design.covered_lateness_steps > design.compute_delay_steps else ''))
    return '\n'.join(lines)


@friendly_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='design', description=__doc__)
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--period', type=float, default=None,
                        help='control period h [s] to design for (default: the scenario\'s)')
    parser.add_argument('--relay-delay', type=int, default=None, metavar='D',
                        help='design for neighbour relays D control periods late (default: the '
                        "scenario's control.relay_delay_steps)")
    parser.add_argument('--realtime', action='store_true',
                        help='design for realtime mode: the compute delay its measured '
                        'latency gives (0 periods at h = 20 ms) and intermittently late forces '
                        '(docs/design.md, "Realtime")')
    parser.add_argument('--input-delay', type=float, default=None, metavar='PERIODS',
                        help='design for a plant that does not wait (robots): every force '
                        'PERIODS control periods late, fractional, with realtime lateness, as '
                        'experiment --plant emulated|robots designs for the delay it measured '
                        '(its latency line and metrics.json "latency")')
    parser.add_argument('--drive', action='store_true',
                        help='design for a driven session (experiment --drive): independent of '
                        'the scenario\'s push profile and duration, realtime timing '
                        '(docs/design.md, "Driven sessions")')
    parser.add_argument('--budget', type=float, default=DEFAULT_BUDGET, metavar='SECONDS',
                        help='wall seconds the search may take; the best design confirmed '
                        f'by then is returned (default {DEFAULT_BUDGET:g})')
    parser.add_argument('--no-cache', action='store_true',
                        help='design again even if the design cache holds this design, and '
                        'do not store it ($XDG_CACHE_HOME/swarm_teleop/designs)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--certify', type=int, nargs='?', const=64, default=None,
                        metavar='SAMPLES', help='also prove the whole proof over the safe set '
                        '(proof.certify; a pre-check at SAMPLES random configurations, default '
                        '64); exit 2 unless every condition is proven')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.budget) and args.budget > 0):
        parser.error(f'--budget: must be a positive number of seconds, got {args.budget:g}')
    scenario = load_scenario(installed_config(args.scenario))
    if args.period is not None:
        scenario = scenario.with_period(args.period)
    if args.relay_delay is not None:
        scenario = scenario.with_relay_delay(args.relay_delay)
    if args.input_delay is not None and not (math.isfinite(args.input_delay) and
                                             args.input_delay >= 0):
        parser.error(f'--input-delay: must be a non-negative number of periods, got '
                     f'{args.input_delay:g}')
    compute_delay, lateness = 0, None
    if args.realtime or args.drive or args.input_delay is not None:  # driven: realtime
        compute_delay, lateness = realtime_timing(scenario.period)
    if args.input_delay is not None:
        compute_delay = args.input_delay
    design, where = design_for(scenario, compute_delay=compute_delay, lateness=lateness,
                               budget=args.budget, driven=args.drive, progress=sys.stderr,
                               use_cache=not args.no_cache)
    print(f'design: {where}', file=sys.stderr)
    report = None
    if args.certify is not None and design.runnable:
        from ..proof import certify
        report = certify(scenario, design, samples=args.certify)
    if args.json:
        out = design.to_dict()
        if report is not None:
            out['certificate'] = jsonable(report)
        print(json.dumps(out))
    else:
        print(f'scenario {scenario.name} ({scenario.source}): N={scenario.n_slaves}, '
              f'n={scenario.dim}, r={scenario.radius:g}, epsilon={scenario.epsilon:g}, '
              f'f_bar={scenario.f_bar:g}, period={scenario.period:g} s')
        if scenario.radius_allowance > 0.0:
            print(f'look-ahead  the law and the design use r - 2d = {scenario.radius:g} '
                  f'between look-ahead points (bodies: r = {scenario.comm_radius:g}, 2d = '
                  f'{scenario.radius_allowance:g}); initial look-ahead links within r - 2d - '
                  f'epsilon = {scenario.radius - scenario.epsilon:g}')
        print(describe(design))
        limits = check_speed_limits(scenario, design) if design.runnable else None
        if limits is not None:
            worst = int(np.argmax(np.array(limits['peak_speed']) / np.array(limits['limit'])))
            print(f'  limits     peak look-ahead speed under the push '
                  f'{_fmt(np.array(limits["peak_speed"]))} m/s against min(v_max, d w_max) = '
                  f'{_fmt(np.array(limits["limit"]))}: '
                  + ('within every limit' if limits['ok'] else
                     f'slave {worst + 1} exceeds its limit: its commands will saturate, '
                     'which voids the guarantee (lower f_bar or raise the damping)'))
        if report is not None:
            for entry in report['conditions'] + report['model_checks']:
                print(f'  proof      {entry["name"]}: {entry["status"]} ({entry["method"]})')
            verdict = report['verdict'] + ('' if report['ok'] else
                                           ': ' + ', '.join(report['failed']))
            print(f'  proof      {verdict} in {report["seconds"]:.1f} s (pre-check: '
                  f'{report["sampling"]})')
    if not design.feasible:
        print(f'design: infeasible: {design.failure}', file=sys.stderr)
        return EXIT_USAGE
    if report is not None and not report['ok']:
        print(f'design: the whole-proof certificate is {report["verdict"].lower()}: '
              f'{", ".join(report["failed"])}', file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == '__main__':
    sys.exit(main())

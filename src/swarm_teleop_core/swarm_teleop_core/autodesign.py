"""``design: auto``: pick Theorem 1's free parameters so that the sampled loop runs at period h
and the swarm follows the operator (README, "Design tool" and "Following").

Theorem 1 is a continuous-time guarantee for any admissible heuristic pick; a sampled controller
whose neighbours' positions arrive late is not covered by it, and many admissible picks are too
stiff to run at a network's period (README, "Choosing the gains"). The search (``optimise``):

1. draws candidate picks (rho, sigma, eta, gamma, zeta, Gamma, B, Q fraction) from a scrambled
   Sobol sequence in log space (seeded, so every process gets the same design), plus a known
   stiffness-aware pick, and keeps those for which Theorem 1 is feasible (steps 2-5);
2. maximises the steady follow speed (``following.steady_push_state``) with Nelder-Mead from
   the fastest samples, subject to Theorem 1 and the sampled-loop predictor of ``optimiser``
   (stable at x(0), settling in time at the travelling state, with the design's delays);
3. confirms the fastest candidates by sampled nonlinear runs: the scenario with every push
   raised to f_bar, the follow run, and with late data every profile of ``validation`` at
   D, D + 2 and 2 D; returns the confirmed design with the highest measured follow speed.

``strategy='ranking'`` is the search of 0d95bb9, kept for comparisons: 257 fixed samples
ranked by f_bar / sum_i (K_i(0) + D_i), filtered by the x(0) spectral radius, confirmed by the
scenario run.

Late data, as the loop will really run: neighbour positions ``relay_delay`` periods old (the
scenario's ``control.relay_delay_steps``) and, in realtime mode, the force computed from state
k applied over step k + 1 (``compute_delay`` = 1): the linearisation is augmented with the
delayed states and the nonlinear runs use the same delays.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Sequence

import numpy as np
from scipy.stats import qmc

from .analysis import law_spectral_radius
from .controllers import swarm_controller
from .design import Design, HeuristicParameters, theorem1_design
from .el_plant import plant_for
from .following import follow_speed as follow_speed_run, following_figure
from .metrics import displacement_along, link_report, potential_series, push_direction
from .optimiser import Evaluator, Limits, objective, optimise
from .period import shorter_period_design
from .robot import RobotModel
from .scenario import Scenario
from .simulate import simulate
from .validation import Lateness, validate_lateness, validate_profiles, validation_delays

# log10 ranges of the searched parameters; the Q fraction is searched linearly.
SEARCH_SPACE = {'rho': (-3.0, 0.0), 'sigma': (-2.0, 1.0), 'eta': (-2.0, 1.0),
                'gamma': (-2.0, 1.0), 'zeta': (-2.0, 1.0), 'Gamma': (0.0, 4.0),
                'B': (-1.0, 3.0)}
Q_FRACTION_RANGE = (0.05, 0.95)
SEED_PICK = {'rho': 0.03, 'sigma': 1.0, 'eta': 0.3, 'gamma': 0.3, 'zeta': 0.3, 'Gamma': 1000.0,
             'B': 30.0, 'q_fraction': 0.3}
MAX_VALIDATION_TIME = 60.0


@dataclass(frozen=True)
class AutoOptions:
    """Knobs of the search (defaults are what ``design: auto`` uses)."""

    candidates: int = 256
    seed: int = 0
    confirm: int = 4
    max_runs: int = 24
    settle_time: float | None = None
    link_margin: float = 0.01
    escalate: int = 4  # when no candidate is confirmed, search once more with this many times
    gain_form: str = 'corrected'  # 'printed': (22) as printed, for comparisons only
    strategy: str = 'optimise'  # 'ranking': the fixed-sample ranking of 0d95bb9 (benchmarks)
    samples: int = 256  # 'optimise': Sobol samples the starts are taken from
    starts: int = 2  # Nelder-Mead starts (the fastest samples that meet the predictor)
    max_evaluations: int = 80  # per start
    late_starts: int = 3  # the same with late data (relay or compute delay): fewer picks work
    late_evaluations: int = 100
    predictor_delay: int | None = None  # relay delay of the predictor (default: the design's)


def candidate_picks(options: AutoOptions) -> list[dict[str, float]]:
    """The heuristic picks tried, in a fixed order."""
    names = list(SEARCH_SPACE)
    sampler = qmc.Sobol(d=len(names) + 1, scramble=True, seed=options.seed)
    count = 2 ** max(1, math.ceil(math.log2(max(2, options.candidates))))
    unit = sampler.random(count)[:options.candidates]
    picks = [dict(SEED_PICK)]
    for row in unit:
        pick = {name: 10.0 ** (lo + (hi - lo) * u)
                for (name, (lo, hi)), u in zip(SEARCH_SPACE.items(), row)}
        lo, hi = Q_FRACTION_RANGE
        pick['q_fraction'] = lo + (hi - lo) * row[-1]
        picks.append(pick)
    return picks


def default_settle_time(scenario: Scenario) -> float:
    """A quarter of the time left after the last push (at least 2 s): slow modes must settle."""
    last_push = 0.0
    for segment in scenario.profile:
        if np.linalg.norm(segment.force) > 0:
            last_push = segment.until
    return max(2.0, (scenario.duration - min(last_push, scenario.duration)) / 4.0)


def validation_profile(scenario: Scenario):
    """The scenario's profile with every non-zero push raised to f_bar (same direction)."""
    def force(t: float) -> np.ndarray:
        f = scenario.operator_force(t)
        norm = float(np.linalg.norm(f))
        return f * (scenario.f_bar / norm) if norm > 0 else f
    return force


def validate(scenario: Scenario, design: Design, period: float,
             controller_name: str = 'tree_connectivity', margin: float = 0.0,
             relay_delay: int = 0, compute_delay: int = 0) -> dict[str, Any]:
    """Sampled nonlinear run of the scenario (pushes at f_bar) with late neighbour data:
    links, margins, following."""
    controller = swarm_controller(controller_name, design, scenario.tree, scenario.positions)
    duration = min(scenario.duration, MAX_VALIDATION_TIME)
    run = simulate(scenario, controller, period=period, duration=duration,
                   profile=validation_profile(scenario), stop_distance=scenario.radius,
                   relay_delay=relay_delay, compute_delay=compute_delay)
    report = link_report(run.x, scenario.tree, scenario.radius)
    complete = (not run.diverged) and run.t[-1] >= duration - 0.5 * period
    vp = potential_series(run.x, scenario.tree, design.P, design.Q, design.r)
    kept = complete and report['connectivity_preserved'] and \
        report['min_margin'] > margin * scenario.radius
    return {'period': period, 'duration': duration, 'links_kept': bool(kept),
            'max_link_distance': report['max_link_distance'], 'min_margin': report['min_margin'],
            'sync_error_final': report['sync_error_final'],
            'centroid_displacement_along_f': displacement_along(run.x, push_direction(run.f)),
            'Vp_max': float(np.max(vp)), 'Vp_bound': design.Vp0 + design.Delta,
            'relay_delay_steps': relay_delay, 'compute_delay_steps': compute_delay,
            'profile': 'scenario profile with every push raised to f_bar'}


def drift_speed_proxy(design: Design, f_bar: float) -> float:
    """The ranking proxy of the ``ranking`` strategy (0d95bb9): f_bar / sum(K_i(0) + D_i).
    It ignores how the coupling c_i = sigma K_i + B_i shares the push (``following``)."""
    return f_bar / float(np.sum(design.K0 + design.D))


def auto_design(scenario: Scenario, period: float | None = None,
                options: AutoOptions | None = None,
                models: Sequence[RobotModel] | None = None, compute_delay: int = 0,
                lateness: Lateness | None = None) -> Design:
    """Search the heuristic parameters; returns the chosen (validated) design or an infeasible
    design whose ``failure`` says which stage eliminated every candidate. Relays are taken
    ``scenario.relay_delay_steps`` periods late.

    Delays leave few stable picks (realtime's compute delay at N = 48: none of 256), so when
    nothing is confirmed the search runs once more with ``escalate`` times the candidates."""
    opts = options or AutoOptions()
    if opts.strategy not in STRATEGIES:
        raise ValueError(f'strategy must be one of {STRATEGIES}, got {opts.strategy!r}')
    search = _search if opts.strategy == 'ranking' else _search_following
    design = search(scenario, period, opts, models, compute_delay, lateness)
    delay = scenario.relay_delay_steps
    if not design.feasible and math.isfinite(design.P) and opts.strategy == 'optimise' and \
            delay > 0 and opts.predictor_delay is None:
        # the optimiser ran to the edge of what D allows and D + 2 or 2 D broke it: predict
        # at the longest delay the validation runs
        opts = replace(opts, predictor_delay=max(validation_delays(delay)))
        design = search(scenario, period, opts, models, compute_delay, lateness)
        design.search = dict(design.search or {}, predictor_delay=opts.predictor_delay)
    if not design.feasible and math.isfinite(design.P) and opts.escalate > 1:
        wider = replace(opts, candidates=opts.candidates * opts.escalate,
                        samples=opts.samples * opts.escalate, escalate=1)
        retry = search(scenario, period, wider, models, compute_delay, lateness)
        retry.search = dict(retry.search or {}, escalated_from=opts.candidates)
        design = retry
    _add_following(scenario, design)
    return design


def _add_following(scenario: Scenario, design: Design) -> None:
    """The following figure of a validated design (README, "Following")."""
    if design.feasible and design.period is not None:
        design.following = following_figure(scenario, design)


STRATEGIES = ('optimise', 'ranking')


def _search_following(scenario: Scenario, period: float | None, opts: AutoOptions,
                      models: Sequence[RobotModel] | None, compute_delay: int,
                      lateness: Lateness | None = None) -> Design:
    """Maximise the steady follow speed subject to Theorem 1 and the sampled-loop predictor
    (``optimiser``), then confirm the fastest candidates by sampled nonlinear runs."""
    delay = scenario.relay_delay_steps
    if delay or compute_delay:
        opts = replace(opts, starts=opts.late_starts, max_evaluations=opts.late_evaluations)
    h = scenario.period if period is None else period
    settle = opts.settle_time or default_settle_time(scenario)
    radius_limit = math.exp(-h / settle)
    predictor_delay = delay if opts.predictor_delay is None else opts.predictor_delay
    evaluator = Evaluator(scenario, h, predictor_delay, compute_delay, models, opts.gain_form)
    picks = candidate_picks(replace(opts, candidates=opts.samples))
    first_failure, feasible = None, []
    for pick in picks:
        item = evaluator(pick, with_radius=False)
        if item.design.feasible and math.isfinite(item.speed):
            feasible.append(item)
        elif first_failure is None:
            first_failure = item.design
    stats: dict[str, Any] = {'strategy': 'optimise', 'candidates': len(picks),
                             'theorem1_feasible': len(feasible),
                             'spectral_radius_limit': radius_limit, 'settle_time': settle,
                             'period': h}
    if not feasible:
        failed = first_failure or evaluator.design(picks[0])
        failed.search = stats
        failed.failure = (f'auto design: none of {len(picks)} candidate picks satisfies '
                          f'Theorem 1; first failure: {failed.failure}')
        return failed
    feasible.sort(key=lambda item: -item.speed)
    limits = Limits(start=1.0, settle=radius_limit)
    settles = []
    for item in feasible:  # the predictor, fastest first, until enough starts meet it
        if evaluator(item.pick).meets(limits):
            settles.append(item)
            if len(settles) >= opts.starts:
                break
    samples = list(evaluator.evaluated)
    best_radius = min(item.radius for item in samples)
    if not settles:  # no sample settles in time (large, slowly mixing trees): stable ones
        limits = Limits(start=1.0, settle=1.0)
    # starts: the fastest samples meeting the predictor, then the best by penalised objective
    meeting = [item for item in samples if item.meets(limits)]
    starts = meeting[:max(1, opts.starts - 1)] if meeting else []
    others = sorted((item for item in samples if item not in starts),
                    key=lambda item: objective(item, limits))
    starts += others[:opts.starts - len(starts)]
    stats.update({'stable': sum(item.radius < 1.0 for item in samples),
                  'best_spectral_radius': best_radius,
                  'best_sample_speed': meeting[0].speed if meeting else math.nan})
    good = optimise(evaluator, [item.pick for item in starts], limits, SEARCH_SPACE,
                    Q_FRACTION_RANGE, opts.max_evaluations)
    stats['settle_requirement_met'] = bool(settles)
    stats.update({'evaluations': len(evaluator.evaluated), 'meeting_predictor': len(good)})
    confirmed: list[tuple[float, Design]] = []
    tried, rejected_below = 0, math.inf
    for item in good:
        if item.speed >= rejected_below:
            continue  # a near copy of a candidate that failed
        tried += 1
        design = item.design
        check = validate(scenario, design, h, margin=opts.link_margin, relay_delay=delay,
                         compute_delay=compute_delay)
        check.update({'spectral_radius': item.radius, 'settle_spectral_radius': item.settle_radius,
                      'steady_follow_speed': item.speed})
        follow = follow_speed_run(scenario, design, period=h, relay_delay=delay,
                                  compute_delay=compute_delay)
        check['follow_speed'] = follow['follow_speed']
        ok = check['links_kept'] and follow['links_kept']
        if ok and (delay or compute_delay):
            check['profiles'] = validate_profiles(scenario, design, h, delay, compute_delay,
                                                  margin=opts.link_margin)
            ok = check['profiles']['links_kept']
        ok = ok and _covers_lateness(scenario, design, h, lateness, check, opts.link_margin)
        check['links_kept'] = bool(ok)
        design.validation = check
        if ok:
            confirmed.append((follow['follow_speed'], design))
        else:
            rejected_below = 0.93 * item.speed  # walk down the speeds: sturdier designs
        if len(confirmed) >= opts.confirm or tried >= opts.max_runs:
            break
    stats.update({'validation_runs': tried, 'confirmed': len(confirmed)})
    if not confirmed:
        worst = feasible[0].design
        worst.feasible = False
        worst.failed_condition = 'sampled stability'
        worst.failure = (f'auto design: {len(feasible)} picks satisfy Theorem 1 but none keeps '
                         f'every link when sampled at h = {h:g} s{_delays(delay, compute_delay)}'
                         f' (best spectral radius {best_radius:.6g}, {stats["stable"]} below 1, '
                         f'{tried} nonlinear runs)')
        worst.search = stats
        return worst
    confirmed.sort(key=lambda item: -item[0])
    chosen = confirmed[0][1]
    chosen.period = h
    chosen.search = stats
    chosen.relay_delay_steps, chosen.compute_delay_steps = delay, compute_delay
    _mark_lateness(chosen, lateness)
    return chosen


def _covers_lateness(scenario: Scenario, design: Design, h: float, lateness: Lateness | None,
                     check: dict[str, Any], margin: float) -> bool:
    """Whether the design keeps every link under ``lateness`` (always, when None); the
    verdict goes into ``check['lateness']``."""
    if lateness is None:
        return True
    check['lateness'] = validate_lateness(scenario, design, h, scenario.relay_delay_steps,
                                          lateness, margin=margin)
    return bool(check['lateness']['links_kept'])


def _mark_lateness(design: Design, lateness: Lateness | None) -> None:
    if lateness is not None:
        design.late_fraction_covered, design.late_burst_covered = \
            lateness.fraction, lateness.burst


def _search(scenario: Scenario, period: float | None, opts: AutoOptions,
            models: Sequence[RobotModel] | None, compute_delay: int,
            lateness: Lateness | None = None) -> Design:
    delay = scenario.relay_delay_steps
    h = scenario.period if period is None else period
    settle = opts.settle_time or default_settle_time(scenario)
    radius_limit = math.exp(-h / settle)
    n = scenario.n_slaves
    feasible: list[tuple[float, dict[str, float], Design]] = []
    first_failure: Design | None = None
    picks = candidate_picks(opts)
    for pick in picks:
        design = theorem1_design(scenario, HeuristicParameters.from_mapping(pick, n), models,
                                 method='auto', gain_form=opts.gain_form)
        if design.feasible:
            feasible.append((drift_speed_proxy(design, scenario.f_bar), pick, design))
        elif first_failure is None:
            first_failure = design
    stats = {'candidates': len(picks), 'theorem1_feasible': len(feasible),
             'spectral_radius_limit': radius_limit, 'settle_time': settle, 'period': h}
    if not feasible:
        failed = first_failure
        assert failed is not None  # every pick was tried and none is feasible
        failed.search = stats
        failed.failure = (f'auto design: none of {len(picks)} candidate picks satisfies '
                          f'Theorem 1; first failure: {failed.failure}')
        return failed
    ranked = []
    for speed, pick, design in feasible:
        radius = law_spectral_radius(scenario.positions, scenario.velocities, scenario.tree,
                                     design.gains(), plant_for(scenario, design, h), h, delay,
                                     compute_delay)
        ranked.append((speed, radius, design))
    best_radius = min(radius for _, radius, _ in ranked)
    settles = sorted((item for item in ranked if item[1] < radius_limit), key=lambda i: -i[0])
    stable = sorted((item for item in ranked if item[1] < 1.0), key=lambda i: i[1])
    order = settles or stable
    stats.update({'stable': len(stable), 'settle_requirement_met': bool(settles),
                  'best_spectral_radius': best_radius})
    confirmed: list[tuple[float, Design]] = []
    tried = 0
    for speed, radius, design in order:
        tried += 1
        check = validate(scenario, design, h, margin=opts.link_margin, relay_delay=delay,
                         compute_delay=compute_delay)
        check['spectral_radius'] = radius
        check['follow_speed'] = follow_speed_run(scenario, design, period=h, relay_delay=delay,
                                                 compute_delay=compute_delay)['follow_speed']
        check['drift_speed_proxy'] = speed
        check['links_kept'] = check['links_kept'] and _covers_lateness(
            scenario, design, h, lateness, check, opts.link_margin)
        design.validation = check
        if check['links_kept']:
            confirmed.append((check['centroid_displacement_along_f'], design))
        if len(confirmed) >= opts.confirm or tried >= opts.max_runs:
            break
    stats.update({'validation_runs': tried, 'confirmed': len(confirmed)})
    if not confirmed:
        worst = feasible[0][2]
        worst.feasible = False
        worst.failed_condition = 'sampled stability'
        worst.failure = (f'auto design: {len(feasible)} picks satisfy Theorem 1 but none keeps '
                         f'every link when sampled at h = {h:g} s{_delays(delay, compute_delay)}'
                         f' (best spectral radius {best_radius:.6g}, {len(stable)} below 1, '
                         f'{tried} nonlinear runs)')
        worst.search = stats
        return worst
    confirmed.sort(key=lambda item: -item[0])
    chosen = confirmed[0][1]
    chosen.period = h
    chosen.search = stats
    chosen.relay_delay_steps, chosen.compute_delay_steps = delay, compute_delay
    _mark_lateness(chosen, lateness)
    return chosen


def _delays(relay_delay: int, compute_delay: int) -> str:
    parts = []
    if relay_delay:
        parts.append(f'neighbour relays {relay_delay} period{"s" * (relay_delay > 1)} late')
    if compute_delay:
        parts.append(f'the force applied {compute_delay} period{"s" * (compute_delay > 1)} '
                     'after its state (realtime)')
    return f' with {" and ".join(parts)}' if parts else ''


def make_design(scenario: Scenario, period: float | None = None,
                models: Sequence[RobotModel] | None = None,
                options: AutoOptions | None = None, compute_delay: int = 0,
                lateness: Lateness | None = None) -> Design:
    """The scenario's design: ``auto`` search, or its explicit parameters (then validated at
    the period so the report says whether the sampled loop keeps the links), both for relays
    ``scenario.relay_delay_steps`` periods late and the force ``compute_delay`` periods late;
    with ``lateness``, also under intermittently late forces (a realtime loop).

    When that delay is not met, the design says so (``failed_condition`` 'relay delay') and
    ``search['longest_relay_delay_met']`` gives the longest relay delay that is."""
    h = scenario.period if period is None else period
    design = _design_at(scenario, h, models, options, compute_delay, lateness)
    if not scenario.point_masses_only and not _validated(design) and math.isfinite(design.P):
        shorter = shorter_period_design(  # arms: a shorter period, reported (period.py)
            scenario, h, lambda sc, hk: _design_at(sc, hk, models, options, compute_delay,
                                                   lateness))
        design = shorter or design
    delay = scenario.relay_delay_steps
    if delay > 0 and not _validated(design) and math.isfinite(design.P):
        met = _longest_delay_met(scenario, delay - 1, h, models, options, compute_delay,
                                 lateness)
        design.feasible = False
        design.failed_condition = 'relay delay'
        longest = ('no relay delay is met, not even 0' if met is None else
                   f'the longest relay delay met is {met} period{"s" * (met != 1)}')
        why = design.failure or 'its sampled run lost a link'
        design.failure = (f'relay delay: no design keeps every link with neighbour relays '
                          f'{delay} period{"s" * (delay != 1)} late at h = {h:g} s; {longest} '
                          f'({why})')
        design.search = dict(design.search or {}, longest_relay_delay_met=met)
    return design


def _longest_delay_met(scenario: Scenario, upper: int, h: float,
                       models: Sequence[RobotModel] | None, options: AutoOptions | None,
                       compute_delay: int, lateness: Lateness | None = None) -> int | None:
    """Largest relay delay in [0, upper] with a validated design, by bisection (a design
    that tolerates a delay is taken to tolerate the shorter ones), or None."""
    def met(delay: int) -> bool:
        return _validated(_design_at(scenario.with_relay_delay(delay), h, models, options,
                                     compute_delay, lateness))
    if not met(0):
        return None
    lo, hi = 0, upper  # met(lo) holds
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if met(mid):
            lo = mid
        else:
            hi = mid - 1
    return lo


def _validated(design: Design) -> bool:
    return design.feasible and bool(design.validation and design.validation['links_kept'])


def _design_at(scenario: Scenario, h: float, models: Sequence[RobotModel] | None,
               options: AutoOptions | None, compute_delay: int,
               lateness: Lateness | None = None) -> Design:
    if isinstance(scenario.design, str):  # 'auto', the only word a scenario may give
        return auto_design(scenario, h, options, models, compute_delay, lateness)
    delay = scenario.relay_delay_steps
    params = HeuristicParameters.from_mapping(scenario.design, scenario.n_slaves)
    design = theorem1_design(scenario, params, models, method='explicit')
    if design.feasible:
        check = validate(scenario, design, h, relay_delay=delay, compute_delay=compute_delay)
        check['spectral_radius'] = law_spectral_radius(
            scenario.positions, scenario.velocities, scenario.tree, design.gains(),
            plant_for(scenario, design, h), h, delay, compute_delay)
        check['follow_speed'] = follow_speed_run(scenario, design, period=h, relay_delay=delay,
                                                 compute_delay=compute_delay)['follow_speed']
        check['links_kept'] = check['links_kept'] and _covers_lateness(
            scenario, design, h, lateness, check, 0.0)
        design.validation = check
        design.period = h if check['links_kept'] else None
        design.relay_delay_steps, design.compute_delay_steps = delay, compute_delay
        _mark_lateness(design, lateness)
        _add_following(scenario, design)
    return design

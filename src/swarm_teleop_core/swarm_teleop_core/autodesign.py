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

import dataclasses
from dataclasses import dataclass, field, replace
import math
from typing import Any, IO, Sequence

import numpy as np
from scipy.stats import qmc

from .analysis import law_spectral_radius
from .anytime import Budget, chunks, DEFAULT_BUDGET, EXPLORE_SHARE, SearchProgress, \
    Workers
from .controllers import swarm_controller
from .design import Design, HeuristicParameters, theorem1_design
from .el_plant import plant_for
from .following import FOLLOW_PUSH_TIME, follow_speed as follow_speed_run, follow_speeds, \
    following_figure
from .metrics import displacement_along, link_report, potential_series, push_direction
from .optimiser import Evaluated, Evaluator, Limits, objective, optimise
from .period import shorter_period_design
from .robot import RobotModel
from .scenario import ForceSegment, Scenario
from .simulate import Run, simulate, Trajectory, simulate_many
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
             relay_delay: int = 0, compute_delay: float = 0) -> dict[str, Any]:
    """Sampled nonlinear run of the scenario (pushes at f_bar) with late neighbour data:
    links, margins, following."""
    controller = swarm_controller(controller_name, design, scenario.tree, scenario.positions)
    duration = min(scenario.duration, MAX_VALIDATION_TIME)
    run = simulate(scenario, controller, period=period, duration=duration,
                   profile=validation_profile(scenario), stop_distance=scenario.radius,
                   relay_delay=relay_delay, compute_delay=compute_delay)
    return _validation_report(scenario, design, run, period, duration, margin, relay_delay,
                              compute_delay)


def validate_many(scenario: Scenario, designs: Sequence[Design], period: float,
                  margin: float = 0.0, relay_delay: int = 0, compute_delay: float = 0
                  ) -> list[dict[str, Any]]:
    """``validate`` of several designs, their runs integrated as one stacked plant
    (``simulate.simulate_many``); the same reports."""
    duration = min(scenario.duration, MAX_VALIDATION_TIME)
    profile = validation_profile(scenario)
    runs = [Run(swarm_controller('tree_connectivity', design, scenario.tree,
                                 scenario.positions), duration, profile=profile)
            for design in designs]
    done = simulate_many(scenario, runs, period=period, stop_distance=scenario.radius,
                         relay_delay=relay_delay, compute_delay=compute_delay)
    return [_validation_report(scenario, design, run, period, duration, margin, relay_delay,
                               compute_delay) for design, run in zip(designs, done)]


def _validation_report(scenario: Scenario, design: Design, run: Trajectory, period: float,
                       duration: float, margin: float, relay_delay: int,
                       compute_delay: float) -> dict[str, Any]:
    """What ``validate`` returns, from its run."""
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


@dataclass
class SearchContext:
    """What one design search shares across its stages: the budget, the progress line and the
    worker processes (``anytime``)."""

    budget: Budget = field(default_factory=Budget)
    progress: SearchProgress = field(default_factory=lambda: SearchProgress(None))
    workers: Workers = field(default_factory=Workers)
    # a search again after one that confirmed nothing (more samples, another predictor, a
    # shorter period): not cut by the budget, which bounds the search once a design exists
    relaxed: bool = False

    def stats(self) -> dict[str, Any]:
        """What ``search['budget']`` reports."""
        return {'seconds': self.budget.seconds if math.isfinite(self.budget.seconds) else None,
                'used': round(self.budget.used(), 3), 'exhausted': self.budget.expired(),
                'workers': self.workers.parallel, 'workers_note': self.workers.fallback}


def auto_design(scenario: Scenario, period: float | None = None,
                options: AutoOptions | None = None,
                models: Sequence[RobotModel] | None = None, compute_delay: float = 0,
                lateness: Lateness | None = None,
                context: SearchContext | None = None) -> Design:
    """Search the heuristic parameters; returns the chosen (validated) design or an infeasible
    design whose ``failure`` says which stage eliminated every candidate. Relays are taken
    ``scenario.relay_delay_steps`` periods late.

    Delays leave few stable picks (realtime's compute delay at N = 48: none of 256), so when
    nothing is confirmed the search runs once more with ``escalate`` times the candidates
    (unless the budget is spent)."""
    opts = options or AutoOptions()
    if opts.strategy not in STRATEGIES:
        raise ValueError(f'strategy must be one of {STRATEGIES}, got {opts.strategy!r}')
    own = context is None
    ctx = context or SearchContext()
    try:
        design = _auto_design(scenario, period, opts, models, compute_delay, lateness, ctx)
    finally:
        if own:
            ctx.workers.close()
    return design


def _auto_design(scenario: Scenario, period: float | None, opts: AutoOptions,
                 models: Sequence[RobotModel] | None, compute_delay: float,
                 lateness: Lateness | None, ctx: SearchContext) -> Design:
    def search(o: AutoOptions) -> Design:
        if o.strategy == 'ranking':
            return _search(scenario, period, o, models, compute_delay, lateness)
        return _search_following(scenario, period, o, models, compute_delay, lateness, ctx)
    design = search(opts)
    delay = scenario.relay_delay_steps
    if not design.feasible and math.isfinite(design.P):
        ctx.relaxed = True  # nothing confirmed: the searches again are not cut by the budget
    if not design.feasible and math.isfinite(design.P) and opts.strategy == 'optimise' and \
            delay > 0 and opts.predictor_delay is None:
        # the optimiser ran to the edge of what D allows and D + 2 or 2 D broke it: predict
        # at the longest delay the validation runs
        opts = replace(opts, predictor_delay=max(validation_delays(delay)))
        design = search(opts)
        design = design.replace(search=dict(design.search or {},
                                            predictor_delay=opts.predictor_delay))
    if not design.feasible and math.isfinite(design.P) and opts.escalate > 1:
        wider = replace(opts, candidates=opts.candidates * opts.escalate,
                        samples=opts.samples * opts.escalate, escalate=1)
        retry = search(wider)
        design = retry.replace(search=dict(retry.search or {}, escalated_from=opts.candidates))
    return _add_following(scenario, design)


def _add_following(scenario: Scenario, design: Design) -> Design:
    """The design with the following figure when it is validated (README, "Following"),
    reusing the follow run of its confirmation when it made one."""
    if design.feasible and design.period is not None:
        run = (design.validation or {}).get('follow_run')
        return design.replace(following=following_figure(scenario, design, measured=run))
    return design


STRATEGIES = ('optimise', 'ranking')
CHUNK = 32  # samples per task of the sample stage


def _evaluate_picks(scenario: Scenario, h: float, predictor_delay: int, compute_delay: float,
                    models: Sequence[RobotModel] | None, gain_form: str,
                    picks: Sequence[dict[str, float]], with_radius: bool) -> list[Evaluated]:
    """Evaluated candidates of ``picks`` (a worker's task)."""
    evaluator = Evaluator(scenario, h, predictor_delay, compute_delay, models, gain_form)
    return [evaluator(pick, with_radius=with_radius) for pick in picks]


def _nelder_mead(scenario: Scenario, h: float, predictor_delay: int, compute_delay: float,
                 models: Sequence[RobotModel] | None, gain_form: str,
                 known: list[Evaluated], start: dict[str, float], limits: Limits,
                 max_evaluations: int, deadline: float) -> list[Evaluated]:
    """One Nelder-Mead start (a worker's task): every candidate it evaluated, in order."""
    evaluator = Evaluator(scenario, h, predictor_delay, compute_delay, models, gain_form)
    evaluator.adopt(known, record=False)
    optimise(evaluator, [start], limits, SEARCH_SPACE, Q_FRACTION_RANGE, max_evaluations,
             deadline=deadline)
    return evaluator.evaluated


def _follow_batch(scenario: Scenario, designs: Sequence[Design], h: float, delay: int,
                  compute_delay: float) -> list[dict[str, Any]]:
    """The follow runs of several candidates, one stacked plant (a worker's task): the
    cheapest run of the confirmation, whose speed ranks the candidates."""
    return follow_speeds(scenario, designs, h, delay, compute_delay)


def _validate_batch(scenario: Scenario, designs: Sequence[Design], h: float, delay: int,
                    compute_delay: float, lateness: Lateness | None, margin: float
                    ) -> list[dict[str, Any]]:
    """The rest of the confirmation of several candidates (a worker's task): the scenario
    at f_bar (one stacked plant), then for each that kept every link, with late data every
    profile of ``validation`` and, with lateness, its patterns."""
    checks = validate_many(scenario, designs, h, margin=margin, relay_delay=delay,
                           compute_delay=compute_delay)
    for design, check in zip(designs, checks):
        ok = check['links_kept']
        if ok and (delay or compute_delay):
            check['profiles'] = validate_profiles(scenario, design, h, delay, compute_delay,
                                                  margin=margin)
            ok = check['profiles']['links_kept']
        ok = ok and _covers_lateness(scenario, design, h, lateness, check, margin,
                                     compute_delay)
        check['links_kept'] = bool(ok)
    return checks


# candidates per worker and batch: a small arm swarm's plant costs far more per step than
# its law, so its runs go in batches (``simulate_many``); point masses' runs cost their law,
# so they go one per worker, as many ahead as there are workers
FOLLOW_BATCH = {'point_masses': 1, 'models': 4}
VALIDATE_BATCH = {'point_masses': 1, 'models': 2}


def _search_following(scenario: Scenario, period: float | None, opts: AutoOptions,
                      models: Sequence[RobotModel] | None, compute_delay: float,
                      lateness: Lateness | None = None,
                      ctx: SearchContext | None = None) -> Design:
    """Maximise the steady follow speed subject to Theorem 1 and the sampled-loop predictor
    (``optimiser``), then confirm the fastest candidates by sampled nonlinear runs.

    Spread over ``ctx.workers``: the samples in chunks, the Nelder-Mead starts side by side,
    the confirmations ahead of time in order (a result is used only where the one-process
    search would have used it, so the design does not depend on the number of workers)."""
    ctx = ctx or SearchContext()
    workers, budget, progress = ctx.workers, ctx.budget, ctx.progress
    delay = scenario.relay_delay_steps
    if delay or compute_delay:
        opts = replace(opts, starts=opts.late_starts, max_evaluations=opts.late_evaluations)
    h = scenario.period if period is None else period
    settle = opts.settle_time or default_settle_time(scenario)
    radius_limit = math.exp(-h / settle)
    predictor_delay = delay if opts.predictor_delay is None else opts.predictor_delay
    evaluator = Evaluator(scenario, h, predictor_delay, compute_delay, models, opts.gain_form)
    common = (scenario, h, predictor_delay, compute_delay, models, opts.gain_form)
    picks = candidate_picks(replace(opts, candidates=opts.samples))
    first_failure, feasible = None, []
    done = 0
    progress.update(stage='sampling')
    for chunk_start in range(0, len(picks), CHUNK * workers.parallel):
        batch = picks[chunk_start:chunk_start + CHUNK * workers.parallel]
        results = workers.map(_evaluate_picks, [(*common, part, False)
                                                for part in chunks(batch, workers.parallel)])
        items = [item for part in results for item in part]
        evaluator.adopt(items, record=False)
        for item in items:
            if item.design.feasible and math.isfinite(item.speed):
                feasible.append(item)
            elif first_failure is None:
                first_failure = item.design
        done += len(items)
        progress.update(tried=len(items),
                        feasible=sum(i.design.feasible and math.isfinite(i.speed)
                                     for i in items))
    stats: dict[str, Any] = {'strategy': 'optimise', 'candidates': done,
                             'theorem1_feasible': len(feasible),
                             'spectral_radius_limit': radius_limit, 'settle_time': settle,
                             'period': h}
    if not feasible:
        failed = first_failure or evaluator.design(picks[0])
        return failed.replace(search=stats, failure=(
            f'auto design: none of {done} candidate picks satisfies Theorem 1; first '
            f'failure: {failed.failure}'))
    feasible.sort(key=lambda item: -item.speed)
    limits = Limits(start=1.0, settle=radius_limit)
    settles = []
    progress.update(stage='predicting')
    step = max(1, 4 * workers.parallel)
    for k in range(0, len(feasible), step):  # the predictor, fastest first, until enough
        batch = feasible[k:k + step]       # starts meet it (in order, as one process would)
        results = workers.map(_evaluate_picks, [(*common, [i.pick for i in part], True)
                                                for part in chunks(batch, workers.parallel)])
        enough = False
        for item in (i for part in results for i in part):
            evaluator.adopt([item], record=True)
            if item.meets(limits):
                settles.append(item)
                if len(settles) >= opts.starts:
                    enough = True
                    break
        progress.update()
        if enough:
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
    progress.update(stage='optimising')
    deadline = math.inf if ctx.relaxed else budget.start + EXPLORE_SHARE * budget.seconds
    stats['nelder_mead_starts'] = 0
    if ctx.relaxed or not budget.expired(EXPLORE_SHARE):
        stats['nelder_mead_starts'] = len(starts)
        runs = workers.map(_nelder_mead, [(*common, samples, item.pick, limits,
                                           opts.max_evaluations, deadline)
                                          for item in starts])
        for run in runs:
            evaluator.adopt(run, record=True)
            progress.update(tried=len(run))
    good = [item for item in evaluator.evaluated if item.meets(limits)]
    good.sort(key=lambda item: -item.speed)
    stats['settle_requirement_met'] = bool(settles)
    stats.update({'evaluations': len(evaluator.evaluated), 'meeting_predictor': len(good)})
    progress.update(stage='confirming', predicted=good[0].speed if good else None)
    confirmed, tried, pruned = _confirm_in_order(scenario, good, h, delay, compute_delay,
                                                 lateness, opts, ctx)
    stats.update({'validation_runs': tried, 'confirmed': len(confirmed),
                  'pruned_slower_than_confirmed': pruned, 'budget': ctx.stats()})
    if not confirmed:
        return feasible[0].design.replace(
            feasible=False, failed_condition='sampled stability', search=stats,
            failure=(f'auto design: {len(feasible)} picks satisfy Theorem 1 but none keeps '
                     f'every link when sampled at h = {h:g} s{_delays(delay, compute_delay)}'
                     f' (best spectral radius {best_radius:.6g}, {stats["stable"]} below 1, '
                     f'{tried} nonlinear runs'
                     + (', the budget ran out' if budget.expired() else '') + ')'))
    confirmed.sort(key=lambda item: -item[0])
    return confirmed[0][1].replace(period=h, search=stats, relay_delay_steps=delay,
                                   compute_delay_steps=compute_delay,
                                   **_lateness_fields(lateness))


def _confirm_in_order(scenario: Scenario, good: list[Evaluated], h: float, delay: int,
                      compute_delay: float, lateness: Lateness | None, opts: AutoOptions,
                      ctx: SearchContext) -> tuple[list[tuple[float, Design]], int, int]:
    """Confirm ``good`` fastest first until ``opts.confirm`` candidates passed (confirmed, or
    kept every link of the follow run but slower than one confirmed), ``opts.max_runs`` were
    tried, or the budget is spent with one confirmed. A candidate within 7 % of one that failed
    is skipped (walk down the speeds: sturdier designs). Each candidate's follow run comes
    first; the full validation only for one at least as fast as the fastest confirmed.

    The runs are made ahead in batches (``FOLLOW_BATCH``, ``VALIDATE_BATCH`` per worker,
    stacked plants, ``simulate_many``) for the candidates the walk may reach; the walk takes
    their results in order, as the one-process walk would, so the design depends neither on
    the batches nor on the number of workers: (confirmed (speed, design), tried, pruned)."""
    workers, budget, progress = ctx.workers, ctx.budget, ctx.progress
    kind = 'point_masses' if scenario.point_masses_only else 'models'
    follow_ahead = FOLLOW_BATCH[kind] * workers.parallel
    validate_ahead = VALIDATE_BATCH[kind] * workers.parallel
    confirmed: list[tuple[float, Design]] = []
    tried = passed = pruned = 0
    rejected_below, best = math.inf, -math.inf
    follows: dict[int, dict[str, Any]] = {}
    checks: dict[int, dict[str, Any]] = {}

    def run_batches(task: Any, indices: list[int], extra: tuple) -> list[dict[str, Any]]:
        parts = list(chunks(indices, workers.parallel))
        results = workers.map(task, [(scenario, [good[i].design for i in part], h, delay,
                                      compute_delay, *extra) for part in parts])
        return [r for part in results for r in part]

    def fetch_follows(i: int) -> None:
        # i and the next candidates the walk may reach (not skipped by now)
        ahead = [j for j in range(i, len(good)) if j not in follows and
                 good[j].speed < rejected_below][:min(follow_ahead, opts.max_runs - tried)]
        for j, run in zip(ahead, run_batches(_follow_batch, ahead, ())):
            follows[j] = run

    def fetch_checks(i: int) -> None:
        # i and the next whose follow run is known and fast enough to need validating
        # whatever the outcome of i's (best only grows, rejected_below only shrinks)
        ahead = [i] + [j for j in range(i + 1, len(good)) if j in follows and j not in checks
                       and follows[j]['links_kept'] and follows[j]['follow_speed'] >= best
                       and good[j].speed < rejected_below][:validate_ahead - 1]
        for j, check in zip(ahead, run_batches(_validate_batch, ahead,
                                               (lateness, opts.link_margin))):
            checks[j] = check

    for i, item in enumerate(good):
        if passed >= opts.confirm or tried >= opts.max_runs or \
                (bool(confirmed) and budget.expired()):
            break
        if item.speed >= rejected_below:
            continue  # a near copy of a candidate that failed (known once it had failed)
        if i not in follows:
            fetch_follows(i)
        follow = follows[i]
        tried += 1
        if follow['links_kept'] and follow['follow_speed'] < best:
            pruned += 1
            passed += 1
            continue
        check: dict[str, Any] = {'spectral_radius': item.radius,
                                 'settle_spectral_radius': item.settle_radius,
                                 'steady_follow_speed': item.speed,
                                 'follow_speed': follow['follow_speed'], 'follow_run': follow,
                                 'period': h, 'pruned': False}
        if not follow['links_kept']:
            check.update({'links_kept': False, 'failed_run': 'the follow run (f_bar push)'})
        else:
            if i not in checks:
                fetch_checks(i)
            check.update(checks[i])
            check['spectral_radius'] = item.radius
        if check['links_kept']:
            confirmed.append((check['follow_speed'], item.design.replace(validation=check)))
            best = max(best, check['follow_speed'])
            passed += 1
        else:
            rejected_below = 0.93 * item.speed
        progress.update(tried=0, best=best if confirmed else None)
    return confirmed, tried, pruned


def _covers_lateness(scenario: Scenario, design: Design, h: float, lateness: Lateness | None,
                     check: dict[str, Any], margin: float, compute_delay: float = 0) -> bool:
    """Whether the design keeps every link under ``lateness`` (always, when None) with the
    force ``compute_delay`` periods late; the verdict goes into ``check['lateness']``."""
    if lateness is None:
        return True
    check['lateness'] = validate_lateness(scenario, design, h, scenario.relay_delay_steps,
                                          lateness, margin=margin, compute_delay=compute_delay)
    return bool(check['lateness']['links_kept'])


def _lateness_fields(lateness: Lateness | None) -> dict[str, float]:
    """The Design fields of the lateness a design was validated for."""
    if lateness is None:
        return {}
    return {'late_fraction_covered': lateness.fraction, 'late_burst_covered': lateness.burst}


def _search(scenario: Scenario, period: float | None, opts: AutoOptions,
            models: Sequence[RobotModel] | None, compute_delay: float,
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
        return failed.replace(search=stats, failure=(
            f'auto design: none of {len(picks)} candidate picks satisfies Theorem 1; first '
            f'failure: {failed.failure}'))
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
            scenario, design, h, lateness, check, opts.link_margin, compute_delay)
        if check['links_kept']:
            confirmed.append((check['centroid_displacement_along_f'],
                              design.replace(validation=check)))
        if len(confirmed) >= opts.confirm or tried >= opts.max_runs:
            break
    stats.update({'validation_runs': tried, 'confirmed': len(confirmed)})
    if not confirmed:
        return feasible[0][2].replace(
            feasible=False, failed_condition='sampled stability', search=stats,
            failure=(f'auto design: {len(feasible)} picks satisfy Theorem 1 but none keeps '
                     f'every link when sampled at h = {h:g} s{_delays(delay, compute_delay)}'
                     f' (best spectral radius {best_radius:.6g}, {len(stable)} below 1, '
                     f'{tried} nonlinear runs)'))
    confirmed.sort(key=lambda item: -item[0])
    return confirmed[0][1].replace(period=h, search=stats, relay_delay_steps=delay,
                                   compute_delay_steps=compute_delay,
                                   **_lateness_fields(lateness))


def _delays(relay_delay: int, compute_delay: float) -> str:
    parts = []
    if relay_delay:
        parts.append(f'neighbour relays {relay_delay} period{"s" * (relay_delay > 1)} late')
    if compute_delay:
        parts.append(f'the force applied {compute_delay:.3g} period{"s" * (compute_delay != 1)} '
                     'after its state (realtime)')
    return f' with {" and ".join(parts)}' if parts else ''


DRIVEN_SETTLE_TIME = 5.0  # s: a driven session's swarm settles as exp(-t / 5 s) once let go
DRIVEN_REST_TIME = 4.0 * DRIVEN_SETTLE_TIME  # its speed is down to e^-4 (2 %) within 20 s


def driven_scenario(scenario: Scenario) -> Scenario:
    """What a driven session (``experiment --drive``) is designed for, whatever the scenario's
    push profile and duration: an operator who pushes slave 1 at f_bar along the first axis
    for ``FOLLOW_PUSH_TIME`` and lets go, then ``DRIVEN_REST_TIME`` to rest; so the settle
    requirement binds with settle = ``DRIVEN_SETTLE_TIME`` (docs/design.md, "Driven
    sessions")."""
    push = np.zeros(scenario.dim)
    push[0] = scenario.f_bar
    profile = (ForceSegment(FOLLOW_PUSH_TIME, push),
               ForceSegment(FOLLOW_PUSH_TIME + DRIVEN_REST_TIME, np.zeros(scenario.dim)))
    duration = FOLLOW_PUSH_TIME + DRIVEN_REST_TIME
    raw = dict(scenario.raw)
    raw['operator'] = dict(raw.get('operator', {}), profile=[
        {'until': seg.until, 'force': seg.force.tolist()} for seg in profile])
    raw['sim'] = dict(raw.get('sim', {}), duration=duration)
    return dataclasses.replace(scenario, profile=profile, duration=duration, raw=raw)


def make_design(scenario: Scenario, period: float | None = None,
                models: Sequence[RobotModel] | None = None,
                options: AutoOptions | None = None, compute_delay: float = 0,
                lateness: Lateness | None = None, budget: float = math.inf,
                progress: IO[str] | None = None, workers: int | None = None,
                driven: bool = False) -> Design:
    """The scenario's design: ``auto`` search, or its explicit parameters (then validated at
    the period so the report says whether the sampled loop keeps the links), both for relays
    ``scenario.relay_delay_steps`` periods late and the force ``compute_delay`` periods late;
    with ``lateness``, also under intermittently late forces (a realtime loop).

    ``budget`` [s]: the search returns the best design confirmed within it (``anytime``);
    ``progress``: a stream for the progress line; ``workers``: processes (default: the
    cores, at most 2); ``driven``: for a driven session (``driven_scenario``).

    When that delay is not met, the design says so (``failed_condition`` 'relay delay') and
    ``search['longest_relay_delay_met']`` gives the longest relay delay that is."""
    from .design_cache import scenario_signature
    if driven:
        scenario = driven_scenario(scenario)
    ctx = SearchContext(Budget(budget), SearchProgress(progress), Workers(workers))
    try:
        design = _make_design(scenario, period, models, options, compute_delay, lateness, ctx)
    finally:
        ctx.workers.close()
    search = dict(design.search or {})
    if driven:
        search['driven_session'] = {
            'settle_time': DRIVEN_SETTLE_TIME, 'rest_within': DRIVEN_REST_TIME,
            'push_direction': [1.0] + [0.0] * (scenario.dim - 1),
            'note': 'designed for a driven session: independent of the scenario profile and '
                    'of --duration'}
    design = design.replace(made_for=scenario_signature(scenario),
                            search=search if design.search is not None or driven else None)
    following = design.following or {}
    ctx.progress.done(f'{"feasible" if design.feasible else "infeasible"}, follow speed '
                      f'{following.get("follow_speed", math.nan):.3g} m/s')
    return design


def _make_design(scenario: Scenario, period: float | None,
                 models: Sequence[RobotModel] | None, options: AutoOptions | None,
                 compute_delay: float, lateness: Lateness | None,
                 ctx: SearchContext) -> Design:
    h = scenario.period if period is None else period
    design = _design_at(scenario, h, models, options, compute_delay, lateness, ctx)
    if not scenario.point_masses_only and not _validated(design) and \
            math.isfinite(design.P):
        ctx.relaxed = True
        shorter = shorter_period_design(  # arms: a shorter period, reported (period.py)
            scenario, h, lambda sc, hk: _design_at(sc, hk, models, options, compute_delay,
                                                   lateness, ctx))
        design = shorter or design
    delay = scenario.relay_delay_steps
    if delay > 0 and not _validated(design) and math.isfinite(design.P):
        ctx.relaxed = True
        met = _longest_delay_met(scenario, delay - 1, h, models, options, compute_delay,
                                 lateness, ctx)
        longest = ('no relay delay is met, not even 0' if met is None else
                   f'the longest relay delay met is {met} period{"s" * (met != 1)}')
        why = design.failure or 'its sampled run lost a link'
        design = design.replace(
            feasible=False, failed_condition='relay delay',
            failure=(f'relay delay: no design keeps every link with neighbour relays '
                     f'{delay} period{"s" * (delay != 1)} late at h = {h:g} s; {longest} '
                     f'({why})'),
            search=dict(design.search or {}, longest_relay_delay_met=met))
    return design


def design_for(scenario: Scenario, compute_delay: float = 0, lateness: Lateness | None = None,
               options: AutoOptions | None = None, budget: float = DEFAULT_BUDGET,
               driven: bool = False, progress: IO[str] | None = None,
               use_cache: bool = True) -> tuple[Design, str]:
    """``make_design`` through the design cache (``design_cache``): what ``design``,
    ``experiment`` and the nodes use. Returns (design, where it came from)."""
    from .design_cache import cached, request_of
    request = request_of(compute_delay, lateness, options, budget, driven)
    if driven:  # keyed by what it is designed for: not the profile, not the duration
        scenario = driven_scenario(scenario)
    return cached(scenario, request, lambda: make_design(
        scenario, options=options, compute_delay=compute_delay, lateness=lateness,
        budget=budget, progress=progress, driven=driven), use_cache)


def _longest_delay_met(scenario: Scenario, upper: int, h: float,
                       models: Sequence[RobotModel] | None, options: AutoOptions | None,
                       compute_delay: float, lateness: Lateness | None = None,
                       ctx: SearchContext | None = None) -> int | None:
    """Largest relay delay in [0, upper] with a validated design, by bisection (a design
    that tolerates a delay is taken to tolerate the shorter ones), or None."""
    def met(delay: int) -> bool:
        return _validated(_design_at(scenario.with_relay_delay(delay), h, models, options,
                                     compute_delay, lateness, ctx))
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
               options: AutoOptions | None, compute_delay: float,
               lateness: Lateness | None = None, ctx: SearchContext | None = None) -> Design:
    if isinstance(scenario.design, str):  # 'auto', the only word a scenario may give
        return auto_design(scenario, h, options, models, compute_delay, lateness, ctx)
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
            scenario, design, h, lateness, check, 0.0, compute_delay)
        design = _add_following(scenario, design.replace(
            validation=check, period=h if check['links_kept'] else None,
            relay_delay_steps=delay, compute_delay_steps=compute_delay,
            **_lateness_fields(lateness)))
    return design

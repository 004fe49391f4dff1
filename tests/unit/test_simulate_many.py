"""Stacked closed loops (``simulate.simulate_many``) and the batched confirmation walk of the
design search: each stacked run is the run ``simulate`` makes alone, and the walk confirms
what a plain one-candidate-at-a-time walk confirms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from swarm_teleop_core import autodesign
from swarm_teleop_core.anytime import Budget, SearchProgress, Workers
from swarm_teleop_core.autodesign import AutoOptions, candidate_picks, SearchContext, \
    validate, validation_profile
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.design import HeuristicParameters, theorem1_design
from swarm_teleop_core.following import follow_speed
from swarm_teleop_core.generate import random_tree_scenario
from swarm_teleop_core.optimiser import Evaluator
from swarm_teleop_core.scenario import load_scenario, parse_scenario
from swarm_teleop_core.simulate import Run, simulate, simulate_many
from swarm_teleop_core.validation import validation_profiles

from .design_checks import NOTE_PICKS

ROOT = Path(__file__).resolve().parents[2]
ARMS = load_scenario(ROOT / 'config' / 'scenarios' / 'arms_2link.yaml')
POINTS = parse_scenario(random_tree_scenario(np.random.default_rng(7), 7,
                                             push_time=3.0, duration=6.0))


def _designs(scenario, count):
    """Theorem 1 feasible designs of the first Sobol picks (stiff and soft ones alike)."""
    out = []
    for pick in candidate_picks(AutoOptions(candidates=64)):
        design = theorem1_design(scenario, HeuristicParameters.from_mapping(
            pick, scenario.n_slaves), method='auto')
        if design.feasible:
            out.append(design)
        if len(out) == count:
            return out
    raise AssertionError('too few feasible picks')


def _runs(scenario, designs):
    """Loops that differ in controller, duration, operator (open loop and reacting) and
    lateness."""
    push = scenario.f_bar * np.eye(scenario.dim)[0]
    steps = int(round(scenario.duration / scenario.period))
    late = np.random.default_rng(3).random((steps + 1, scenario.n_slaves)) < 0.2
    reacting = validation_profiles(scenario, designs[0])[-1].force
    runs = []
    for k, design in enumerate(designs):
        controller = swarm_controller('tree_connectivity', design, scenario.tree,
                                      scenario.positions)
        runs.append(Run(controller, scenario.duration * (0.5 + 0.5 * (k % 2)),
                        profile=(lambda t: push) if k % 3 else validation_profile(scenario)))
    runs.append(Run(runs[0].controller, scenario.duration, feedback=reacting, late=late))
    return runs


@pytest.mark.parametrize('scenario', [POINTS, ARMS], ids=['point masses', 'arms'])
@pytest.mark.parametrize('relay_delay, compute_delay', [(0, 0), (2, 1)])
def test_each_stacked_run_is_the_run_made_alone(scenario, relay_delay, compute_delay):
    runs = _runs(scenario, _designs(scenario, 5))
    stacked = simulate_many(scenario, runs, stop_distance=scenario.radius,
                            relay_delay=relay_delay, compute_delay=compute_delay)
    lengths = set()
    for run, got in zip(runs, stacked):
        alone = simulate(scenario, run.controller, duration=run.duration,
                         profile=run.profile, feedback=run.feedback, late=run.late,
                         stop_distance=scenario.radius, relay_delay=relay_delay,
                         compute_delay=compute_delay)
        for name in ('t', 'x', 'v', 'u', 'K', 'f'):
            assert np.array_equal(getattr(got, name), getattr(alone, name), equal_nan=True), \
                name
        assert got.diverged == alone.diverged
        lengths.add(len(got.t))
    assert len(lengths) > 1  # loops ended at different steps: the stack shrank on the way
    assert simulate_many(scenario, []) == []


def _key(design):
    return (design.rho, design.sigma, float(design.B[0]), design.Q)


def _plain_walk(scenario, good, h, margin, confirm, max_runs):
    """The confirmation walk one candidate at a time (autodesign's rules, written plainly)."""
    confirmed, tried, pruned = [], 0, 0
    rejected_below, best, passed = math.inf, -math.inf, 0
    for item in good:
        if passed >= confirm or tried >= max_runs:
            break
        if item.speed >= rejected_below:
            continue
        tried += 1
        follow = follow_speed(scenario, item.design, period=h, relay_delay=0,
                              compute_delay=0)
        if follow['links_kept'] and follow['follow_speed'] < best:
            pruned += 1
            passed += 1
            continue
        ok = follow['links_kept'] and validate(scenario, item.design, h,
                                               margin=margin)['links_kept']
        if ok:
            confirmed.append((follow['follow_speed'], _key(item.design)))
            best = max(best, follow['follow_speed'])
            passed += 1
        else:
            rejected_below = 0.93 * item.speed
    return confirmed, tried, pruned


@pytest.mark.parametrize('ahead', [1, 2, 3])
@pytest.mark.parametrize('slowest_first', [False, True])
def test_the_batched_confirmation_walk_confirms_what_the_plain_walk_does(monkeypatch, ahead,
                                                                         slowest_first):
    """Fastest first, as the search orders them, and slowest first (every candidate that
    keeps its links is then the fastest so far: validations are made ahead)."""
    scenario = POINTS
    monkeypatch.setitem(autodesign.FOLLOW_BATCH, 'point_masses', ahead)
    monkeypatch.setitem(autodesign.VALIDATE_BATCH, 'point_masses', ahead)
    evaluator = Evaluator(scenario, scenario.period, 0, 0)
    picks = [NOTE_PICKS[2][0]] + candidate_picks(AutoOptions(candidates=48))
    good = [item for item in (evaluator(pick, with_radius=False) for pick in picks)
            if item.design.feasible and math.isfinite(item.speed)]
    good.sort(key=lambda item: -item.speed)
    if slowest_first:  # of those that keep every link (a failure would stop the walk)
        good = [item for item in good[:12] if _plain_walk(scenario, [item], scenario.period,
                                                          0.01, 1, 1)[0]][::-1]
    opts = AutoOptions(confirm=4, max_runs=10)
    ctx = SearchContext(Budget(), SearchProgress(None), Workers(1))
    confirmed, tried, pruned = autodesign._confirm_in_order(
        scenario, good, scenario.period, 0, 0, None, opts, ctx)
    speeds, plain_tried, plain_pruned = _plain_walk(scenario, good, scenario.period,
                                                    opts.link_margin, opts.confirm,
                                                    opts.max_runs)
    assert [(speed, _key(design)) for speed, design in confirmed] == speeds
    assert (tried, pruned) == (plain_tried, plain_pruned)
    if slowest_first:  # several confirmed in turn
        assert len(speeds) > 1
    else:  # one confirmed, the slower ones pruned, faster ones rejected
        assert speeds and pruned and tried > len(speeds) + pruned
    for speed, design in confirmed:  # each with its own runs' reports
        alone = validate(scenario, design, scenario.period, margin=opts.link_margin)
        assert design.validation['links_kept'] and design.validation['follow_speed'] == speed
        for name in ('max_link_distance', 'min_margin', 'centroid_displacement_along_f'):
            assert design.validation[name] == alone[name], name

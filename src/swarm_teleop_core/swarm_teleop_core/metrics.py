"""Run metrics computed from sampled positions (shared by the runner and MCAP re-analysis)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .graph import Tree
from .law import psi


def link_lengths(positions: np.ndarray, tree: Tree) -> np.ndarray:
    """||x_ij(t)|| for samples (T, N, n) -> (T, N-1)."""
    e = tree.edge_array
    return np.linalg.norm(positions[:, e[:, 0]] - positions[:, e[:, 1]], axis=-1)


def potential_series(positions: np.ndarray, tree: Tree, P: float, Q: float, r: float
                     ) -> np.ndarray:
    """V_p(t) of (3) for samples (T, N, n); inf once a link reaches r - Q... (outside (2))."""
    e = tree.edge_array
    x_e = positions[:, e[:, 0]] - positions[:, e[:, 1]]
    values = psi(x_e, P, Q, r)
    d = np.linalg.norm(x_e, axis=-1)
    values = np.where(d < r, values, np.inf)  # the barrier is only meaningful below r
    return values.sum(axis=-1)


def centroid_displacement(positions: np.ndarray) -> np.ndarray:
    """Centroid at the end minus centroid at the start."""
    return positions[-1].mean(axis=0) - positions[0].mean(axis=0)


def displacement_along(positions: np.ndarray, direction: np.ndarray) -> float:
    """Centroid displacement projected on a direction (e.g. the operator force)."""
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        return 0.0
    return float(centroid_displacement(positions) @ (np.asarray(direction) / norm))


def push_direction(forces: np.ndarray) -> np.ndarray:
    """Mean direction of the operator force over a run (zero if it never pushed)."""
    total = np.asarray(forces, dtype=float).sum(axis=0)
    norm = float(np.linalg.norm(total))
    return total / norm if norm > 0 else np.zeros_like(total)


def link_report(positions: np.ndarray, tree: Tree, r: float) -> dict[str, Any]:
    """Per-link and overall connectivity figures of a run."""
    lengths = link_lengths(positions, tree)
    finite = np.where(np.isfinite(lengths), lengths, np.inf)
    max_d = finite.max(axis=0)
    links = [{'i': i + 1, 'j': j + 1, 'max_distance': float(m), 'min_margin': float(r - m),
              'broken': bool(m >= r)} for (i, j), m in zip(tree.edges, max_d)]
    last = positions[-1]
    e = tree.edge_array
    return {
        'connectivity_preserved': bool(np.all(max_d < r)),
        'links': links,
        'max_link_distance': float(max_d.max()),
        'min_margin': float(r - max_d.max()),
        'sync_error_final': float(np.linalg.norm(last[e[:, 0]] - last[e[:, 1]], axis=-1).max()),
    }


# Units and definitions of the figures in metrics.json (written next to them as "definitions").
DEFINITIONS = {
    'unit': 'the unit of the coordinates, r, link lengths and margins (from the slave model: '
            'm for point masses, rad for joint-space arms); the "m" below read in it',
    'connectivity_preserved': 'bool: every initial tree link stayed shorter than r in every '
                              'recorded step',
    'links': 'per tree edge (1-based ids): max_distance [m], min_margin = r - max_distance [m], '
             'broken (max_distance >= r)',
    'max_link_distance': 'm: the longest any tree link got',
    'min_margin': 'm: r - max_link_distance (negative once a link broke)',
    'sync_error_final': 'm: the longest tree link at the last step (0 when synchronised)',
    'samples': 'count: steps at which every slave state was recorded',
    'incomplete_samples': 'count: steps left out because some slave state was not recorded',
    'final_positions': 'm: positions of the slaves (1..N) at the last step',
    'centroid_displacement': 'm: centroid at the end minus centroid at the start',
    'centroid_displacement_along_f': 'm: centroid_displacement projected on push_direction',
    'push_direction': 'unit vector: mean direction of the operator force over the run',
    'follow_speed': 'm/s: the centroid speed along the operator force over the last half of '
                    'the run\'s longest push (README "Following"; null if it never pushed)',
    'design_follow_speed': 'm/s: the design\'s follow speed, offline: a constant f_bar push '
                           'for 8 s, speed over its last 4 s (README "Following")',
    'Vp_max': 'J: the largest V_p(t) of (3) over the run',
    'Vp_bound': 'J: V_p(0) + Delta of Theorem 1 (Prop. 2: V_p below it keeps every link)',
    'Vp_bound_held': 'bool: Vp_max <= Vp_bound',
    'psi_max': 'J: P r^2 / Q, the barrier value at |x_ij| = r (Prop. 1)',
    'K_max': 'the largest K_i(t) reported by any slave (null for linear_consensus)',
    'speed_final_max': 'm/s: the fastest slave at the last step',
    'missed_steps': 'count: lockstep steps taken without some input (timed out)',
    'latency_median_ms': 'ms (wall): state published -> first force for it, median',
    'latency_p99_ms': 'ms (wall): the same, 99th percentile',
    'publish_median_ms': 'ms (wall): from the start of a step\'s publication to its last '
                         'state out (the world\'s own share of the latency), median',
    'publish_p99_ms': 'ms (wall): the same, 99th percentile',
    'relays_dropped': 'count: relayed poses dropped by fault injection',
    'sim_time': 's (sim): the last recorded step',
    'wall_time': 's (wall): the whole run, start-up included',
    'control_rate_median_hz': 'Hz (wall): control steps per wall second, median over the '
                              'slaves; in lockstep this is how fast the machine ran, not 1/h',
    'control_rate_min_hz': 'Hz (wall): the slowest slave',
    'nominal_control_rate_hz': 'Hz (sim): 1/h',
    'real_time_factor': 'sim seconds per wall second while stepping',
    'neighbour_reports': 'what slaves said of their neighbours: lost (silent beyond hold_time; '
                         'held_since: when it was first held at its last position) or back, '
                         'at sim time [s]',
    'events': 'nodes that died (sim_time: last step answered), interruptions, the end of a '
              'driven session by the operator (ended_by_operator: how) and, with --hosts, '
              'host_down / host_up (host, address, its slaves, sim and wall time)',
    'controller': 'the law the slaves ran (tree_connectivity, or a baseline)',
    'mode': 'clock mode: lockstep or realtime',
    'input_mode': "the master bridge's mode: profile (the scenario's force), twist, joy or "
                  'topic (a force device)',
    'drive': 'the device of a driven session (--drive), null otherwise',
    'namespace': 'the swarm namespace its nodes and topics ran in (--namespace; / the root)',
    'design_method': 'auto (searched) or explicit (the scenario\'s parameters)',
    'faults': 'injected relay drop probability, relay delay [periods] and seed',
    'design_relay_delay_steps': 'periods: the relay delay the design was validated for',
    'design_compute_delay_steps': 'periods: the compute delay the design was validated for '
                                  '(an input delay on a plant: fractional)',
    'latency': 'realtime: the pose -> force latency the design covered [ms] (covered_ms) and '
               'where it came from (source: measured on this host for this layout, declared '
               'by --latency, or assumed), the input delay designed for [periods, s] and its '
               'parts [s], what the run measured (run_p99_ms, run_median_ms) and whether it '
               'exceeded what was covered',
    'design_late_fraction_covered': 'realtime: the fraction of forces one period late the '
                                    'design was validated for (and 1 s of every force late)',
    'late_steps': 'count (realtime): steps at whose end some live slave\'s newest force was '
                  'not the one for that step',
    'worst_lateness_periods': 'periods (realtime): the most late a force was when applied',
    'held_ticks': 'count (realtime, on_overload slow): ticks the world held its step rather '
                  'than apply a force later than the design covers (null: not a realtime '
                  'world)',
    'real_time_factor_changes': 'realtime, on_overload slow: each change of the world\'s '
                                'real-time factor (sim time, step, from, to, slow/recover)',
    'processes': 'per process: cpu_s (user + system CPU seconds while it ran), rss_mib and '
                 'peak_rss_mib (resident memory, MiB)',
    'memory_total_mib': 'MiB: the sum of every process\'s peak resident memory',
    'runtime': 'executor, slaves per process, monitor decimation, overload policy of the run',
    'hosts': '--hosts runs: per host (index) its namespace, address, interface, processes '
             '(nodes) and slaves; rx/tx bytes and packets through its interface over the run '
             '(kernel counters); latency_median_ms / latency_p99_ms (wall ms) from the '
             "recorder's arrival of a slave's state to its arrival of the force for it",
    'startup': 'the middleware (rmw, discovery simple/server, the server\'s address) and the '
               'wall seconds from just before the processes were started until they were '
               'started (processes_started_s), the recorder had discovered a publisher of '
               'every topic (publishers_seen_s), the first step came (first_step_s) and the '
               'processes '
               'were stopped (stopped_s); with --hosts the rx/tx bytes and packets through '
               'each host\'s interface until the first step (traffic: discovery, nearly all)',
    'safety': 'the safety watchdog (docs/safety.md): watchdog (whether one reported), events '
              '(each e-stop: rule, reason, slaves, sim_time and wall_time of the trip; each '
              'resume: sim_time), estops (their number), stopped_at_end',
    'plant': 'what the swarm drove (sim, emulated, robots); for emulated robots the '
             'ground-truth body links (max per link, min margin, links kept), follow speed and '
             'the state ages at the network',
}


def body_link_summary(t: np.ndarray, centres: np.ndarray, tree: Any,
                      radius: float) -> dict[str, Any]:
    """Centre-to-centre tree links of the bodies (ground truth, shape (T, N, 2)) against the
    communication radius r: the longest of each link over the run, the smallest margin, and
    whether every link stayed below r; the centroid's displacement from first to last."""
    centres = np.asarray(centres, dtype=float)
    if centres.ndim != 3 or len(centres) == 0:
        return {'samples': 0}
    lengths = np.array([tree.link_lengths(c) for c in centres])  # (T, E)
    longest = lengths.max(axis=0)
    centroid = centres.mean(axis=1)
    return {'samples': int(len(centres)), 'duration': float(t[-1] - t[0]),
            'radius': float(radius), 'max_link': longest.tolist(),
            'min_margin': float(radius - longest.max()),
            'links_kept': bool(longest.max() < radius),
            'centroid_displacement': (centroid[-1] - centroid[0]).tolist()}


def definitions(unit: str = 'm') -> dict[str, str]:
    """``DEFINITIONS`` in the swarm's coordinate unit (``Scenario.unit``: m for point masses,
    rad for joint-space arms, whose coordinates, r and link lengths are joint angles)."""
    if unit == 'm':
        return dict(DEFINITIONS)
    out = {}
    for key, text in DEFINITIONS.items():
        if text.startswith('m/s:'):
            text = f'{unit}/s:' + text[4:]
        elif text.startswith('m:'):
            text = f'{unit}:' + text[2:]
        out[key] = text.replace('[m]', f'[{unit}]')
    return out

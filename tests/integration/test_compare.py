"""``compare``: several recorded runs in one figure and one table, from their bags alone."""

from __future__ import annotations

import json
import subprocess

from swarm_bringup.processes import executable

from .harness import fresh_domain_id, run_experiment, TWO_SLAVES, write_scenario


def test_compare_draws_two_controllers_from_their_bags(tmp_path):
    for controller in ('tree_connectivity', 'linear_consensus'):
        run_experiment(tmp_path / controller, '--no-plots', '--controller', controller,
                       duration=3.0)
    out = tmp_path / 'comparison'
    done = subprocess.run([str(executable('swarm_bringup', 'compare')),
                           str(tmp_path / 'tree_connectivity'),
                           str(tmp_path / 'linear_consensus' / 'run.mcap'), '--out', str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = json.loads((out / 'comparison.json').read_text())
    # each run named with what ran (the figure's legend too)
    assert [r['run'] for r in rows] == ['tree_connectivity (lockstep)',
                                        'linear_consensus (lockstep)']
    saved = json.loads((tmp_path / 'tree_connectivity' / 'metrics.json').read_text())
    assert rows[0]['max_link_distance'] == saved['max_link_distance']  # the same analysis
    assert rows[1]['K_max'] is None  # linear consensus has no K_i(t)
    for fmt in ('png', 'svg', 'pdf'):
        assert (out / f'comparison.{fmt}').stat().st_size > 10_000
    assert '| tree_connectivity (lockstep) | default_six_planar | lockstep | True |' in \
        done.stdout
    assert 'warning' not in done.stderr  # one scenario
    assert (rows[0]['controller'], rows[0]['mode']) == ('tree_connectivity', 'lockstep')
    # a run of another scenario is compared too, with a warning
    other = write_scenario(tmp_path, TWO_SLAVES, 'two.yaml')
    done = subprocess.run([str(executable('swarm_bringup', 'experiment')), str(other), '--out',
                           str(tmp_path / 'two'), '--no-plots', '--duration', '1',
                           '--domain-id', str(fresh_domain_id())], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    mixed = subprocess.run([str(executable('swarm_bringup', 'compare')),
                            str(tmp_path / 'tree_connectivity'), str(tmp_path / 'two'), '--out',
                            str(tmp_path / 'mixed')], capture_output=True, text=True,
                           timeout=300)
    assert mixed.returncode == 0, mixed.stderr
    assert 'the runs are of 2 different scenarios (default_six_planar, two)' in mixed.stderr
    assert '| two (tree_connectivity, lockstep) | two | lockstep |' in mixed.stdout


def test_compare_names_a_run_it_cannot_read(tmp_path):
    missing = tmp_path / 'nowhere'
    done = subprocess.run([str(executable('swarm_bringup', 'compare')), str(missing), '--out',
                           str(tmp_path / 'out')], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and 'Traceback' not in done.stderr
    assert str(missing) in done.stderr and 'neither a run directory' in done.stderr
    assert not (tmp_path / 'out').exists()  # a failed compare leaves no folder it created

"""Where the slaves of a --hosts run go, and how the emulated network is named (no root)."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, strategies as st
import pytest

from swarm_bringup import experiment
from swarm_bringup.hosts import default_host_map, HostNetwork, load_host_map
from swarm_teleop_core import topics
from swarm_teleop_core.errors import ScenarioError, SwarmTeleopError

from tests.integration.harness import DEFAULT_SCENARIO


@given(st.integers(1, 120), st.integers(2, 40))
def test_the_default_map_puts_every_slave_on_one_slave_host_in_even_blocks(n, k):
    if n < k - 1:
        with pytest.raises(SwarmTeleopError, match='slave hosts for'):
            default_host_map(n, k)
        return
    hosts = default_host_map(n, k)
    assert sorted(hosts) == list(range(1, k))  # host 0 runs no slave
    assert [i for ids in hosts.values() for i in ids] == list(range(1, n + 1))
    sizes = [len(ids) for ids in hosts.values()]
    assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1


@given(st.lists(st.integers(1, 60), min_size=1, max_size=30, unique=True))
def test_id_lists_print_compactly_and_read_back(ids):
    text = topics.format_slave_ids(ids)
    assert topics.parse_slave_ids(text) == ids
    assert len(text.split(',')) <= len(ids)


def test_names_and_subnet_derive_from_the_domain_id_so_runs_coexist():
    a, b = HostNetwork(17, 3), HostNetwork(18, 3)
    assert [h.namespace for h in a.hosts] == ['swarm17-h0', 'swarm17-h1', 'swarm17-h2']
    assert a.switch == 'swarm17-net' and a.subnet == '10.231.17.0/24'
    assert [h.address for h in a.hosts] == ['10.231.17.1', '10.231.17.2', '10.231.17.3']
    names = {h.namespace for h in a.hosts} | {a.switch}
    assert not names & ({h.namespace for h in b.hosts} | {b.switch})
    assert not {h.address for h in a.hosts} & {h.address for h in b.hosts}


def test_a_host_map_file_places_the_slaves(tmp_path: Path):
    path = tmp_path / 'hosts.yaml'
    path.write_text('hosts:\n  1: [1, 2, 6]\n  2: "3-5"\n')
    assert load_host_map(path, 6, 3) == {1: [1, 2, 6], 2: [3, 4, 5]}


def test_every_problem_of_a_host_map_is_reported_at_once(tmp_path: Path):
    path = tmp_path / 'hosts.yaml'
    path.write_text('hosts:\n  0: [1]\n  1: [1, 2, 9]\n  2: [2, "x"]\n  3: "2-"\nhost: {1: [3]}\n')
    with pytest.raises(ScenarioError) as info:
        load_host_map(path, 6, 3)
    text = str(info.value)
    assert f'{path}: hosts.0: host index must be an integer in 1..2' in text
    assert 'hosts.1: slave 9 does not exist (ids are 1..6)' in text
    assert "hosts.2: 'x' is not a slave id" in text
    assert 'hosts.3: host index must be an integer in 1..2' in text
    assert 'hosts: slaves 3-6 are on no host' in text
    assert f'{path}: host: unknown key (allowed: hosts)' in text  # a typo is not ignored


@pytest.mark.parametrize('text, reason', [
    ('', 'the file is empty'), ('hosts: [1, 2]', 'must map host indices'),
    ('hosts: {1: [1, 2, 3, 4, 5, 6], 2: [6]}', 'slave 6 is already on host 1'),
    (':\n- [', 'not valid YAML')])
def test_bad_host_maps_are_refused_with_the_reason(tmp_path: Path, text, reason):
    path = tmp_path / 'hosts.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError, match=reason):
        load_host_map(path, 6, 3)


def test_without_root_hosts_are_refused_with_exit_2(monkeypatch, capsys, tmp_path: Path):
    monkeypatch.setattr('os.geteuid', lambda: 1000)
    code = experiment.main([str(DEFAULT_SCENARIO), '--out', str(tmp_path), '--hosts', '3'])
    assert code == 2
    err = capsys.readouterr().err
    assert '--hosts needs root' in err and 'Traceback' not in err
    assert not (tmp_path / 'run.mcap').exists()  # refused before anything ran


@pytest.mark.parametrize('argv, reason', [
    (['--hosts', '1'], '--hosts must be >= 2'),
    (['--host-map', 'x.yaml'], '--host-map needs --hosts'),
    (['--hosts', '3', '--live'], '--live cannot be combined with --hosts')])
def test_bad_host_options_are_usage_errors(capsys, tmp_path: Path, argv, reason):
    with pytest.raises(SystemExit) as info:
        experiment.main([str(DEFAULT_SCENARIO), '--out', str(tmp_path), *argv])
    assert info.value.code == 2 and reason in capsys.readouterr().err

"""The runner's run configuration: every default resolved, validated once, immutable."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from swarm_bringup.cli import build_parser, parse_config
from swarm_bringup.runconfig import default_slaves_per_process, RunConfig, UsageError
from swarm_teleop_core.errors import ScenarioError, SwarmTeleopError

from tests.integration.harness import DEFAULT_SCENARIO


def config_of(tmp_path: Path, *argv: str, environ: dict[str, str] | None = None) -> RunConfig:
    args = build_parser().parse_args([str(DEFAULT_SCENARIO), '--out', str(tmp_path), *argv])
    return RunConfig.from_args(args, environ={'ROS_DOMAIN_ID': '42'} if environ is None
                               else environ)


def test_the_defaults_are_resolved_once(tmp_path):
    config = config_of(tmp_path)
    assert config.mode == 'lockstep' and config.compute_delay_steps == 0
    assert config.domain_id == 42 and config.out == tmp_path
    assert config.slaves_per_process == default_slaves_per_process(6)
    assert dict(config.placement) == {0: (1, 2, 3, 4, 5, 6)}
    assert config.input_mode == 'profile' and config.input_topic == ''
    assert config.world_duration == 30.0 and config.time_limit == 60.0 + 30.0 * 30.0
    assert config.scenario.n_slaves == 6 and config.scenario_file == str(DEFAULT_SCENARIO)
    assert config.node_scenario_file == tmp_path / 'scenario.yaml'
    assert config.design_file == tmp_path / 'design.json'


def test_the_options_change_the_configuration(tmp_path):
    config = config_of(tmp_path, '--duration', '2', '--relay-delay', '2',
                       '--slaves-per-process', '4', '--domain-id', '7', '--timeout', '9')
    assert config.scenario.duration == 2.0 and config.world_duration == 2.0
    assert config.scenario.relay_delay_steps == 2 and config.relay_delay_steps == 2
    assert config.slaves_per_process == 4 and config.domain_id == 7
    assert config.time_limit == 9.0
    blind = config_of(tmp_path, '--relay-delay', '2', '--design-relay-delay', '0')
    assert blind.scenario.relay_delay_steps == 0 and blind.relay_delay_steps == 2


@pytest.mark.parametrize('drive, bridge', [('twist', 'twist'), ('keyboard', 'twist'),
                                           ('joy', 'joy'), ('wrench', 'topic')])
def test_a_driven_session_is_realtime_and_open_ended(tmp_path, drive, bridge):
    config = config_of(tmp_path, '--drive', drive)
    assert config.mode == 'realtime' and config.compute_delay_steps == 0
    assert config.lateness is not None and config.covered_lateness_steps == 1
    assert config.input_mode == bridge and config.input_topic.startswith('/')
    assert config.world_duration == 0.0 and config.time_limit == float('inf')
    assert config_of(tmp_path, '--drive', drive, '--duration', '5').world_duration == 5.0


def test_hosts_place_the_slaves_in_blocks_or_as_the_map_says(tmp_path):
    assert dict(config_of(tmp_path, '--hosts', '3').placement) == {1: (1, 2, 3),
                                                                   2: (4, 5, 6)}
    host_map = tmp_path / 'hosts.yaml'
    host_map.write_text("hosts: {1: [1, 3, 5], 2: '2,4,6'}\n")
    config = config_of(tmp_path, '--hosts', '3', '--host-map', str(host_map))
    assert dict(config.placement) == {1: (1, 3, 5), 2: (2, 4, 6)}


def test_the_domain_comes_from_the_environment_unless_given(tmp_path):
    assert config_of(tmp_path, environ={'ROS_DOMAIN_ID': '5'}).domain_id == 5
    assert config_of(tmp_path, '--domain-id', '9', environ={'ROS_DOMAIN_ID': '5'}
                     ).domain_id == 9
    assert 1 <= config_of(tmp_path, environ={}).domain_id <= 100


def test_the_configuration_is_immutable(tmp_path):
    config = config_of(tmp_path)
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.mode = 'realtime'  # type: ignore[misc]
    with pytest.raises(TypeError):
        config.placement[0] = (1,)  # type: ignore[index]
    assert isinstance(config.placement[0], tuple)
    changed = dataclasses.replace(config, controller='fixed_gain')  # a new one, if needed
    assert changed.controller == 'fixed_gain' and config.controller == 'tree_connectivity'


@pytest.mark.parametrize('argv, reason', [
    (['--drive', 'twist', '--mode', 'lockstep'], '--drive runs in realtime'),
    (['--speed', '0'], '--speed must be positive'),
    (['--drive', 'joy', '--hosts', '3'], '--drive cannot be combined with --hosts'),
    (['--hosts', '1'], '--hosts must be >= 2'),
    (['--host-map', 'x.yaml'], '--host-map needs --hosts K'),
    (['--hosts', '3', '--live'], '--live cannot be combined with --hosts'),
    (['--slaves-per-process', '0'], '--slaves-per-process must be >= 1'),
    (['--monitor-every', '0'], '--monitor-every must be >= 1'),
    (['--live', '70000'], '--live: the port must be in 0..65535')])
def test_options_that_do_not_go_together_are_usage_errors(tmp_path, capsys, argv, reason):
    with pytest.raises(UsageError, match=reason.replace('.', r'\.')):
        config_of(tmp_path, *argv)
    with pytest.raises(SystemExit) as info:  # what the command line says: argparse's usage
        parse_config([str(DEFAULT_SCENARIO), '--out', str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert info.value.code == 2 and 'usage: experiment' in err and reason in err


def test_a_bad_scenario_or_host_map_names_the_problem(tmp_path):
    with pytest.raises(SwarmTeleopError, match='--duration must be positive, got -1'):
        config_of(tmp_path, '--duration', '-1')
    host_map = tmp_path / 'hosts.yaml'
    host_map.write_text('hosts: {1: [1, 2, 3]}\n')
    with pytest.raises(ScenarioError, match='on no host'):
        config_of(tmp_path, '--hosts', '3', '--host-map', str(host_map))
    with pytest.raises(ScenarioError, match='cannot read file'):
        parse_config([str(tmp_path / 'missing.yaml'), '--out', str(tmp_path)])


def test_the_default_is_one_slave_process_per_core():
    assert default_slaves_per_process(6, 2) == 3
    assert default_slaves_per_process(48, 2) == 24
    assert default_slaves_per_process(5, 2) == 3
    assert default_slaves_per_process(1, 8) == 1

"""The middleware of a run (--rmw, --discovery): the environment of every process, the
discovery server and the Zenoh routers in the launch plan, and the refusals. No process is
started: only Fast DDS is installed on the development machine, so the other middlewares are
checked through the configuration and the environment the runner would give them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from swarm_bringup import middleware
from swarm_bringup.cli import build_parser, parse_config
from swarm_bringup.launch_plan import DISCOVERY_SERVER, launch_plan, RECORDER
from swarm_bringup.middleware import base_environment, check_rmw, find_server_tool, \
    Middleware, parse_server_address, rmw_installed, server_address, ServerAddress
from swarm_teleop_core.errors import SwarmTeleopError

from tests.integration.harness import DEFAULT_SCENARIO
from .test_runconfig import config_of


def test_a_server_address_is_ipv4_and_a_port():
    assert parse_server_address('10.0.0.1:11811') == ServerAddress('10.0.0.1', 11811)
    assert parse_server_address('127.0.0.1') == ServerAddress('127.0.0.1', 0)
    for bad, why in (('robot.local:11811', 'not an IPv4 address'),
                     ('10.0.0.1:0', 'the port must be'), ('10.0.0.1:70000', 'the port must be'),
                     ('10.0.0.1:x', 'the port must be'), ('10.0.0:11811', 'not an IPv4')):
        with pytest.raises(ValueError, match=why):
            parse_server_address(bad)


def test_the_server_is_on_host_0_with_a_port_of_its_domain():
    # one server per domain: a server joins its clients whatever their ROS_DOMAIN_ID
    assert server_address(None, 42, None) == ServerAddress('127.0.0.1', 11811 + 42)
    assert server_address(None, 7, '10.231.7.1') == ServerAddress('10.231.7.1', 11818)
    assert server_address('127.0.0.1:12000', 7, None) == ServerAddress('127.0.0.1', 12000)
    assert server_address('10.231.7.1:12000', 7, '10.231.7.1').port == 12000
    # loopback with --hosts means host 0 (the slaves' hosts could not reach 127.0.0.1)
    assert server_address('127.0.0.1', 7, '10.231.7.1').address == '10.231.7.1'
    with pytest.raises(ValueError, match="host 0, whose address is 10.231.7.1"):
        server_address('10.231.7.3:11811', 7, '10.231.7.1')
    with pytest.raises(ValueError, match='loopback'):
        server_address('192.168.1.5:11811', 7, None)


def test_simple_discovery_keeps_todays_environment(tmp_path):
    config = config_of(tmp_path)
    assert (config.rmw, config.discovery, config.discovery_server) == \
        ('rmw_fastrtps_cpp', 'simple', None)
    plan = launch_plan(config)
    assert DISCOVERY_SERVER not in plan.names
    assert all('ROS_DISCOVERY_SERVER' not in spec.env for spec in plan.processes)


def test_the_server_runs_first_on_host_0_and_every_node_is_its_client(tmp_path):
    config = config_of(tmp_path, '--discovery', 'server', '--hosts', '3')
    plan = launch_plan(config)
    assert plan.names[0] == DISCOVERY_SERVER
    server = plan[DISCOVERY_SERVER]
    assert server.host == 0 and server.slaves == () and server.ros_arguments == ()
    assert Path(server.command[0]).name == 'fast-discovery-server'
    assert server.command[1:] == ('-i', '0', '-l', '10.231.42.1', '-p', str(11811 + 42))
    libs = server.env['LD_LIBRARY_PATH'].split(':')
    assert any(p.endswith('ros_fastrtps.libs') for p in libs)  # tinyxml2 and OpenSSL
    assert any((Path(p) / 'libfastrtps.so.2.14').exists() for p in libs)
    assert 'ROS_DISCOVERY_SERVER' not in server.env  # a server, not a client
    for spec in plan.processes[1:]:
        assert spec.env['ROS_DISCOVERY_SERVER'] == f'10.231.42.1:{11811 + 42}'
        assert spec.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert plan.names_by_host()[0] == ['world_sim', 'master_bridge', RECORDER,
                                       DISCOVERY_SERVER, 'safety_watchdog']


def test_on_this_machine_the_server_and_its_clients_stay_on_loopback(tmp_path):
    plan = launch_plan(config_of(tmp_path, '--discovery', 'server'))
    assert plan[DISCOVERY_SERVER].command[-4:] == ('-l', '127.0.0.1', '-p', '11853')
    for spec in plan.processes[1:]:
        assert spec.env['ROS_DISCOVERY_SERVER'] == '127.0.0.1:11853'
        assert spec.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert Middleware(server=ServerAddress('127.0.0.1', 11853)).by_hand()[
        'ROS_SUPER_CLIENT'] == 'TRUE'


def test_fast_dds_variables_only_under_fast_dds(tmp_path):
    fast = config_of(tmp_path, '--hosts', '3')
    cyclone = dataclasses.replace(fast, rmw='rmw_cyclonedds_cpp')
    for spec in launch_plan(fast).processes:
        assert spec.env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
        assert spec.env['FASTRTPS_DEFAULT_PROFILES_FILE'].endswith('fastdds_profiles.xml')
        assert ('FASTDDS_BUILTIN_TRANSPORTS' in spec.env) == (spec.host != 0)
    for spec in launch_plan(cyclone).processes:
        assert spec.env['RMW_IMPLEMENTATION'] == 'rmw_cyclonedds_cpp'
        assert not set(spec.env) & set(middleware.FASTDDS_VARIABLES)
        uri = spec.env['CYCLONEDDS_URI']
        assert uri.startswith('file://') and uri.endswith('config/dds/cyclonedds.xml')
        text = Path(uri[len('file://'):]).read_text()
        assert '<MaxAutoParticipantIndex>119</MaxAutoParticipantIndex>' in text
    user = {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml', 'ROS_DISCOVERY_SERVER': 'x:1',
            'ROS_SUPER_CLIENT': 'TRUE', 'CYCLONEDDS_URI': 'file:///etc/c.xml', 'HOME': '/root'}
    assert base_environment(user, 'rmw_cyclonedds_cpp') == {
        'CYCLONEDDS_URI': 'file:///etc/c.xml', 'HOME': '/root'}
    # a user's own profile stays; an exported discovery server never applies to a run
    assert base_environment(user, 'rmw_fastrtps_cpp') == {
        'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml', 'HOME': '/root'}


def test_zenoh_gets_a_router_per_host_connected_to_host_0s(tmp_path):
    config = dataclasses.replace(config_of(tmp_path, '--hosts', '3'), rmw='rmw_zenoh_cpp')
    plan = launch_plan(config)
    routers = [s for s in plan.processes if s.package == 'rmw_zenoh_cpp']
    assert [(s.name, s.executable, s.host) for s in routers] == [
        ('zenoh_router_h0', 'rmw_zenohd', 0), ('zenoh_router_h1', 'rmw_zenohd', 1),
        ('zenoh_router_h2', 'rmw_zenohd', 2)]
    port = 7447 + 42
    quiet = 'scouting/multicast/enabled=false'  # no other run's router is found by chance
    assert routers[0].env['ZENOH_CONFIG_OVERRIDE'] == \
        f'listen/endpoints=["tcp/0.0.0.0:{port}"];{quiet}'
    assert routers[2].env['ZENOH_CONFIG_OVERRIDE'] == (
        f'listen/endpoints=["tcp/0.0.0.0:{port}"];{quiet};'
        f'connect/endpoints=["tcp/10.231.42.1:{port}"]')
    for spec in plan.processes:
        if spec not in routers:  # every session connects to its own host's router
            assert spec.env['ZENOH_CONFIG_OVERRIDE'] == \
                f'connect/endpoints=["tcp/127.0.0.1:{port}"]'
            assert spec.env['ZENOH_ROUTER_CHECK_ATTEMPTS'] == '0'
        assert not set(spec.env) & set(middleware.FASTDDS_VARIABLES)
    single = launch_plan(dataclasses.replace(config_of(tmp_path), rmw='rmw_zenoh_cpp'))
    assert [s.name for s in single.processes if s.package == 'rmw_zenoh_cpp'] == \
        ['zenoh_router']
    assert single['zenoh_router'].env['ZENOH_CONFIG_OVERRIDE'] == \
        f'listen/endpoints=["tcp/127.0.0.1:{port}"];{quiet}'


def test_an_rmw_that_is_not_installed_is_refused_naming_its_package(tmp_path):
    assert rmw_installed('rmw_fastrtps_cpp')
    check_rmw('rmw_fastrtps_cpp')
    for name, package in (('rmw_cyclonedds_cpp', 'ros-jazzy-rmw-cyclonedds-cpp'),
                          ('rmw_zenoh_cpp', 'ros-jazzy-rmw-zenoh-cpp')):
        with pytest.raises(SwarmTeleopError, match=f'install the package {package}'):
            check_rmw(name, installed=False)
    # the machine's truth: where one is installed the option is accepted, else refused
    for name in ('rmw_cyclonedds_cpp', 'rmw_zenoh_cpp'):
        if rmw_installed(name):
            assert config_of(tmp_path, '--rmw', name).rmw == name
        else:
            with pytest.raises(SwarmTeleopError, match=middleware.RMWS[name]):
                config_of(tmp_path, '--rmw', name)
    assert rmw_installed('rmw_cyclonedds_cpp', prefixes=[], library_path=[]) is False
    lib = tmp_path / 'lib'
    lib.mkdir()
    (lib / 'librmw_cyclonedds_cpp.so').write_bytes(b'')
    assert rmw_installed('rmw_cyclonedds_cpp', prefixes=[str(tmp_path)], library_path=[])


def test_a_missing_server_tool_is_a_clear_error(tmp_path):
    with pytest.raises(SwarmTeleopError, match='fast-discovery-server.*is not installed'):
        find_server_tool([str(tmp_path)])
    assert find_server_tool().path.name == 'fast-discovery-server'


@pytest.mark.parametrize('argv, reason', [
    (('--discovery', 'server', '--discovery-server', 'base:11811'), 'not an IPv4 address'),
    (('--discovery', 'server', '--discovery-server', '10.0.0.1:99999'), 'port must be'),
    (('--discovery', 'server', '--discovery-server', '10.1.2.3'), 'loopback'),
    (('--discovery-server', '127.0.0.1:11811'), 'needs --discovery server'),
    (('--discovery', 'server', '--rmw', 'rmw_cyclonedds_cpp'), 'needs --rmw rmw_fastrtps_cpp'),
    (('--no-multicast',), 'needs --hosts'),
    (('--startup-timeout', '0'), 'must be positive'),
    (('--rmw', 'rmw_connextdds'), 'invalid choice'),
])
def test_bad_middleware_options_are_usage_errors(tmp_path, capsys, argv, reason):
    with pytest.raises(SystemExit) as exc:
        parse_config([str(DEFAULT_SCENARIO), '--out', str(tmp_path), *argv], build_parser())
    assert exc.value.code == 2
    assert reason in capsys.readouterr().err

"""Each ``config/params/*.yaml`` names exactly the parameters its node declares, with the
declared defaults; a parameter that is not set there is named in a comment saying why
(``# name: ...``). The declared set and defaults are read from the running node itself
(its list_parameters / get_parameters services), not from the source."""

from __future__ import annotations

import re

import pytest
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python
import yaml

from .harness import DEFAULT_SCENARIO, ROOT

UNICYCLES = ROOT / 'config' / 'scenarios' / 'unicycles.yaml'

# declared by rclpy for every node, not by ours
BUILT_IN = {'use_sim_time', 'start_type_description_service'}
NODES = {'world_sim.yaml': ('world_sim_node', 'world_sim', 'world_sim', {}),
         'slave.yaml': ('swarm_slave_node', 'slave', 'slave_1', {'slave_id': 1}),
         'master_bridge.yaml': ('master_bridge_node', 'master_bridge', 'master_bridge', {}),
         'safety_watchdog.yaml': ('swarm_safety', 'safety_watchdog', 'safety_watchdog', {}),
         'swarm_network.yaml': ('world_sim_node', 'swarm_network', 'swarm_network',
                                {'scenario_file': str(UNICYCLES)}),
         'robot_bridge.yaml': ('robot_bridge', 'robot_bridge', 'bridge_1',
                               {'scenario_file': str(UNICYCLES), 'args': ['--slaves', '1']}),
         'robot_emulator.yaml': ('robot_emulator', 'robot_emulator', 'robot_emulator',
                                 {'scenario_file': str(UNICYCLES)})}


def _flatten(values: dict, prefix: str = '') -> dict:
    """ROS parameter YAML: nested keys are dotted names (axis_linear: {x: 1} is axis_linear.x)."""
    flat = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _commented(text: str) -> set[str]:
    """Names given in a comment line ``# name: why`` (a parameter deliberately not set)."""
    return set(re.findall(r'^\s*#\s*([a-z_][a-z0-9_.]*)\s*:', text, flags=re.M))


def _declared(system, node: str, timeout: float = 60.0) -> dict:
    probe = system.probe
    listing = probe.node.create_client(ListParameters, f'/{node}/list_parameters')
    getting = probe.node.create_client(GetParameters, f'/{node}/get_parameters')
    probe.spin_until(lambda: listing.service_is_ready() and getting.service_is_ready(),
                     timeout, f'the parameter services of {node}', system.group)
    names = _call(probe, system, listing, ListParameters.Request()).result.names
    answer = _call(probe, system, getting, GetParameters.Request(names=names))
    return {n: parameter_value_to_python(v) for n, v in zip(names, answer.values)}


def _call(probe, system, client, request, attempts: int = 4):
    """The service's answer; the request is sent again when no answer came within 15 s (on
    a loaded machine a request sent just after discovery can be lost before the server's
    reply writer has matched this client)."""
    for attempt in range(attempts):
        future = client.call_async(request)
        try:
            probe.spin_until(future.done, 15, f'{client.srv_name}', system.group)
            return future.result()
        except AssertionError as exc:
            if 'timed out' not in str(exc) or attempt == attempts - 1:
                raise
            client.remove_pending_request(future)


@pytest.mark.parametrize('params_file', sorted(NODES))
def test_a_params_file_names_exactly_what_its_node_declares_with_its_defaults(
        system, params_file):
    package, executable, node, extra = NODES[params_file]
    # the defaults: the node started without any params file
    params = {'scenario_file': str(DEFAULT_SCENARIO), **extra}
    arguments = params.pop('args', [])
    system.start(node, package, executable, *arguments, **params)
    declared = {k: v for k, v in _declared(system, node).items() if k not in BUILT_IN}
    text = (ROOT / 'config' / 'params' / params_file).read_text()
    values = {k: v for k, v in _flatten(yaml.safe_load(text)['/**']['ros__parameters']).items()
              if k not in BUILT_IN}
    explained = _commented(text) - set(values)
    assert set(values) | explained == set(declared), (
        f'{params_file}: missing {sorted(set(declared) - set(values) - explained)}, '
        f'not declared {sorted((set(values) | explained) - set(declared))}')
    for name, value in values.items():
        default = declared[name]
        same = value == pytest.approx(default) if isinstance(default, (int, float)) and \
            not isinstance(default, bool) else value == default
        if isinstance(default, list):
            same = list(value) == pytest.approx(list(default))
        assert same, f'{params_file}: {name} is {value!r}, the node declares {default!r}'

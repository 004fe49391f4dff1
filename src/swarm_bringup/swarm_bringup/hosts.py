"""Emulated hosts for a run across a network: Linux network namespaces joined by a bridge.

``HostNetwork(domain_id, k)`` makes K namespaces ``swarm<D>-h0`` .. ``swarm<D>-h<K-1>``, each
with one interface ``eth0`` (address ``10.231.<D>.<k+1>/24``), plugged by a veth pair into a
Linux bridge that lives in a namespace of its own, ``swarm<D>-net``. Nothing is created in
the machine's own namespace, so no packet of the run can leave the machine, and deleting the
namespaces removes every veth and the bridge with them. Names and subnet derive from the
domain id, so two runs with different ids coexist.

Inside a host, DDS discovers over that subnet only (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``)
and Fast DDS uses UDP only: its shared-memory transport would reach across namespaces (they
share /dev/shm) and carry the data around the links this emulates.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
import json
import os
from pathlib import Path
import shutil
import subprocess
from typing import Any

from swarm_teleop_core.errors import SwarmTeleopError

SUBNET_PREFIX = '10.231'
INTERFACE = 'eth0'
NETNS_DIR = Path('/var/run/netns')
_CLONE_NEWNET = 0x40000000


@dataclass(frozen=True)
class Host:
    """One emulated host: its namespace, its interface's address, its port on the bridge."""

    index: int
    namespace: str
    address: str
    port: str  # the veth end on the bridge, in the switch namespace

    def to_dict(self) -> dict[str, Any]:
        return {'namespace': self.namespace, 'address': self.address,
                'interface': INTERFACE}


def host_address(domain_id: int, host: int) -> str:
    """The address of emulated host ``host`` of a run in domain ``domain_id``."""
    return f'{SUBNET_PREFIX}.{domain_id}.{host + 1}'


def host_environment(env: dict[str, str]) -> dict[str, str]:
    """The ROS environment of a process inside a host namespace: discovery over the host's
    subnet, Fast DDS over UDP only (see the module docstring)."""
    env = dict(env)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    return env


class HostNetwork:
    """The namespaces, veth pairs and bridge of one run (create, use, remove)."""

    def __init__(self, domain_id: int, n_hosts: int, multicast: bool = True) -> None:
        if not 2 <= n_hosts <= 250:
            raise SwarmTeleopError(f'--hosts must be in 2..250, got {n_hosts}')
        if not 0 <= domain_id <= 255:
            raise SwarmTeleopError(f'--hosts needs a domain id in 0..255, got {domain_id}')
        self.prefix = f'swarm{domain_id}-'
        self.switch = f'{self.prefix}net'
        self.subnet = f'{SUBNET_PREFIX}.{domain_id}.0/24'
        self.hosts = [Host(k, f'{self.prefix}h{k}', host_address(domain_id, k), f'h{k}')
                      for k in range(n_hosts)]
        self.multicast = multicast
        self.created = False

    # --- life cycle -------------------------------------------------------------------------
    @staticmethod
    def check_privileges() -> None:
        """Refuse early, with the reason, where namespaces cannot be made."""
        if os.geteuid() != 0:
            raise SwarmTeleopError('--hosts needs root (it creates network namespaces, veth '
                                   'pairs and a bridge): run it as root, or without --hosts')
        if shutil.which('ip') is None:
            raise SwarmTeleopError("--hosts needs iproute2's `ip` command, which is not "
                                   'installed')

    def create(self) -> None:
        """Build the network (removing a leftover of a killed run with the same names first);
        on any failure, remove what was made and raise."""
        self.check_privileges()
        self.remove()
        self.created = True
        try:
            _ip('netns', 'add', self.switch)
            _ip('-n', self.switch, 'link', 'add', 'br0', 'type', 'bridge')
            if not self.multicast:  # forward no multicast: snooping on, no group registered,
                # so nothing is flooded to a port whose flooding is off (below)
                _ip('-n', self.switch, 'link', 'set', 'br0', 'type', 'bridge',
                    'mcast_snooping', '1')
            _ip('-n', self.switch, 'link', 'set', 'br0', 'up')
            for host in self.hosts:
                _ip('netns', 'add', host.namespace)
                _ip('-n', host.namespace, 'link', 'set', 'lo', 'up')
                _ip('-n', self.switch, 'link', 'add', host.port, 'type', 'veth', 'peer', 'name',
                    INTERFACE, 'netns', host.namespace)
                _ip('-n', self.switch, 'link', 'set', host.port, 'master', 'br0', 'up')
                if not self.multicast:
                    _bridge('-n', self.switch, 'link', 'set', 'dev', host.port, 'mcast_flood',
                            'off')
                _ip('-n', host.namespace, 'addr', 'add', f'{host.address}/24', 'dev', INTERFACE)
                _ip('-n', host.namespace, 'link', 'set', INTERFACE, 'up')
                # DDS discovery is multicast: route it to the bridge (there is no default
                # route); without that route no multicast leaves a host (--no-multicast)
                if self.multicast:
                    _ip('-n', host.namespace, 'route', 'add', '224.0.0.0/4', 'dev', INTERFACE)
                else:  # nor does any host send it (Fast DDS names the interface itself)
                    _ip('-n', host.namespace, 'link', 'set', INTERFACE, 'multicast', 'off')
        except SwarmTeleopError:
            self.remove()
            raise

    def remove(self) -> list[str]:
        """Delete every namespace of this run (idempotent); returns what could not be
        deleted."""
        failed = []
        for name in self.leftovers():
            try:
                _ip('netns', 'delete', name)
            except SwarmTeleopError as exc:
                failed.append(f'{name}: {exc}')
        self.created = False
        return failed

    def leftovers(self) -> list[str]:
        """Namespaces with this run's names that exist now."""
        names = [h.namespace for h in self.hosts] + [self.switch]
        return [name for name in names if (NETNS_DIR / name).exists()]

    # --- use --------------------------------------------------------------------------------
    def command(self, host: int) -> list[str]:
        """Prefix that runs a command inside host ``host`` (``ip netns exec`` execs it, so the
        process keeps the pid the runner started)."""
        return ['ip', 'netns', 'exec', self.hosts[host].namespace]

    def enter(self, host: int) -> None:
        """Move the calling thread (and the threads it starts from now on) into a host's
        network namespace; called before any DDS participant exists."""
        libc = ctypes.CDLL(None, use_errno=True)
        fd = os.open(NETNS_DIR / self.hosts[host].namespace, os.O_RDONLY)
        try:
            if libc.setns(fd, _CLONE_NEWNET) != 0:
                raise SwarmTeleopError(f'cannot enter {self.hosts[host].namespace}: '
                                       f'{os.strerror(ctypes.get_errno())}')
        finally:
            os.close(fd)

    def set_link(self, host: int, up: bool) -> None:
        """Plug or unplug a host's cable (its port on the bridge)."""
        _ip('-n', self.switch, 'link', 'set', self.hosts[host].port, 'up' if up else 'down')

    def link_states(self) -> dict[int, bool]:
        """Whether each host's port on the bridge is up."""
        links = _ip_json('-n', self.switch, 'link', 'show')
        up = {link['ifname'].split('@')[0]: 'UP' in link.get('flags', []) for link in links}
        return {h.index: up.get(h.port, False) for h in self.hosts}

    def counters(self) -> dict[int, dict[str, int]]:
        """Bytes and packets through each host's interface (from its kernel statistics)."""
        result = {}
        for host in self.hosts:
            try:
                link = _ip_json('-s', '-n', host.namespace, 'link', 'show', INTERFACE)[0]
            except (SwarmTeleopError, IndexError):
                continue
            stats = link.get('stats64', link.get('stats', {}))
            result[host.index] = {f'{way}_{what}': int(stats[way][what])
                                  for way in ('rx', 'tx') for what in ('bytes', 'packets')}
        return result


def _ip(*args: str) -> str:
    done = subprocess.run(['ip', *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise SwarmTeleopError(f'`ip {" ".join(args)}` failed: {done.stderr.strip()}')
    return done.stdout


def _bridge(*args: str) -> str:
    done = subprocess.run(['bridge', *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise SwarmTeleopError(f'`bridge {" ".join(args)}` failed: {done.stderr.strip()}')
    return done.stdout


def _ip_json(*args: str) -> list[dict[str, Any]]:
    return json.loads(_ip('-j', *args) or '[]')


def default_host_map(n_slaves: int, n_hosts: int) -> dict[int, list[int]]:
    """Slaves 1..N in contiguous blocks, as even as possible, over hosts 1..K-1 (host 0 runs
    the world, the master bridge and the recorder)."""
    if n_slaves < n_hosts - 1:
        raise SwarmTeleopError(f'--hosts {n_hosts}: {n_hosts - 1} slave hosts for '
                               f'{n_slaves} slaves; use at most {n_slaves + 1} hosts')
    bounds = [round(k * n_slaves / (n_hosts - 1)) for k in range(n_hosts)]
    return {k + 1: list(range(bounds[k] + 1, bounds[k + 1] + 1)) for k in range(n_hosts - 1)}


def load_host_map(path: str | Path, n_slaves: int, n_hosts: int) -> dict[int, list[int]]:
    """A ``--host-map`` file: ``hosts:`` mapping host index (1..K-1) to slave ids, as a list
    or a string such as ``"1-4,7"``. Every problem is reported at once, naming the file and
    the field; every slave must be on exactly one host."""
    import yaml
    from swarm_teleop_core import topics
    from swarm_teleop_core.errors import ScenarioError
    source = str(path)
    try:
        document = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ScenarioError(source, '', f'cannot read the host map ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ScenarioError(source, '', f'not valid YAML ({exc})') from None
    if document is None:
        raise ScenarioError(source, '', 'the file is empty: a host map is "hosts: {1: [1, 2], '
                            '2: [3, 4]}"')
    entries = document.get('hosts') if isinstance(document, dict) else None
    if not isinstance(entries, dict) or not entries:
        raise ScenarioError(source, 'hosts', 'must map host indices (1..K-1) to slave ids, '
                            'e.g. "hosts: {1: [1, 2], 2: [3, 4]}"')
    problems: list[tuple[str, str]] = [(str(key), 'unknown key (allowed: hosts)')
                                       for key in document if key != 'hosts']
    placed: dict[int, int] = {}
    result: dict[int, list[int]] = {}
    for key, value in entries.items():
        where = f'hosts.{key}'
        if not isinstance(key, int) or isinstance(key, bool) or not 1 <= key < n_hosts:
            problems.append((where, f'host index must be an integer in 1..{n_hosts - 1} '
                             f'(--hosts {n_hosts}; host 0 runs the world)'))
            continue
        if isinstance(value, list):
            bad = [v for v in value if not isinstance(v, int) or isinstance(v, bool)]
            if bad:
                problems.append((where, f'{bad[0]!r} is not a slave id (a list of ids, or a '
                                 'string like "1-4,7")'))
                continue
            ids = list(value)
        else:
            try:
                ids = topics.parse_slave_ids(value, where)
            except ValueError as exc:
                problems.append((where, str(exc).split(': ', 1)[-1]))
                continue
        for i in ids:
            if not 1 <= i <= n_slaves:
                problems.append((where, f'slave {i} does not exist (ids are 1..{n_slaves})'))
            elif i in placed:
                problems.append((where, f'slave {i} is already on host {placed[i]}'))
            else:
                placed[i] = key
        result[key] = [i for i in ids if placed.get(i) == key]
    missing = [i for i in range(1, n_slaves + 1) if i not in placed]
    if missing:
        problems.append(('hosts', f'slaves {topics.format_slave_ids(missing)} are on no host'))
    if problems:
        (field, reason), more = problems[0], problems[1:]
        raise ScenarioError(source, field, reason, more)
    return {k: v for k, v in sorted(result.items()) if v}

"""Watching the run's processes: the normal end, dead nodes (fatal or tolerated), time-outs."""

from __future__ import annotations

from dataclasses import dataclass, field
import re
import sys
from typing import Any, Callable, Mapping

from swarm_teleop_core.topics import format_slave_ids

from .hosts import HostNetwork
from .processes import ProcessGroup
from .rundata import RunData

EXIT_NODE_DIED = 1


@dataclass
class Supervisor:
    """Decides, poll by poll, whether the run goes on, ended, or must stop (and why)."""

    group: ProcessGroup
    data: RunData
    limit: float  # wall seconds
    tolerate_slave_death: bool = False
    say: Callable[[str], None] = field(default=lambda text: print(text, file=sys.stderr))
    events: list[dict[str, Any]] = field(default_factory=list)
    tolerated: set[str] = field(default_factory=set)
    code: int = 0
    reason: str = 'finished'
    network: HostNetwork | None = None  # --hosts: whose links are watched
    placement: Mapping[int, tuple[int, ...]] = field(default_factory=dict)
    # process name -> the slaves it runs (the launch plan's), for the processes that run any
    slaves_of: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    link_check_every: float = 0.25  # wall seconds
    # told the ids of every slave whose process ended, at once (the world then stops waiting
    # for them and relaying them, instead of noticing their silence)
    on_slave_death: Callable[[list[int]], None] | None = None
    dead_slaves: list[int] = field(default_factory=list)
    _links: dict[int, bool] = field(default_factory=dict)
    _links_checked: float = -1e9
    world: str = 'world_sim'  # the process whose normal end is the run's (launch plan's world)

    def world_finished(self) -> bool:
        return any(name == self.world and rc == 0 for name, rc in self.group.exited())

    def poll(self, wall: float, drain_last: Callable[[], None]) -> bool:
        """True while the run should go on; sets ``code`` and ``reason`` when it ends."""
        ended = self.group.exited()
        if any(name == self.world and rc == 0 for name, rc in ended):
            drain_last()  # what the last steps sent
            if not [(n, rc) for n, rc in ended if n != self.world and n not in self.tolerated]:
                return False
        if not self._watch_links(wall):
            return False
        failed = [(n, rc) for n, rc in ended if not (n == self.world and rc == 0)
                  and n not in self.tolerated]
        if self.tolerate_slave_death:
            for name, rc in failed:
                if self.slaves_of.get(name):
                    sim = self.data.last_status.get('sim_time', 0.0)
                    self.events.append({'event': 'node_died', 'node': name, 'exit_code': rc,
                                        'sim_time': sim, 'wall_time': wall})
                    self.tolerated.add(name)
                    self.say(f'experiment: {name} died (exit code {rc}) at t = {sim:.2f} s; '
                             'continuing without it')
                    self.dead_slaves += [i for i in self.slaves_of[name]
                                         if i not in self.dead_slaves]
                    if self.on_slave_death is not None:
                        self.on_slave_death(list(self.dead_slaves))
            failed = [(n, rc) for n, rc in failed if n not in self.tolerated]
        if failed:
            name, rc = failed[0]
            sim = self.data.last_status.get('sim_time', 0.0)
            self.events.append({'event': 'node_died', 'node': name, 'exit_code': rc,
                                'sim_time': sim, 'wall_time': wall})
            self.code = EXIT_NODE_DIED
            self.reason = f'node {name} died (exit code {rc}) at t = {sim:.2f} s'
            tail = self.group.tail(name)
            suffix = f'; its log ends:\n{tail}' if tail else ''
            self.say(f'experiment: error: {self.reason}{suffix}')
            return False
        if wall > self.limit:
            self.code, self.reason = EXIT_NODE_DIED, f'timed out after {self.limit:g} s wall time'
            self.say(f'experiment: error: {self.reason}')
            return False
        return True

    def _watch_links(self, wall: float) -> bool:
        """--hosts: a slave host's link going down (or back up) is an event; without
        ``tolerate_slave_death`` a host down ends the run, as a dead slave would."""
        if self.network is None or wall - self._links_checked < self.link_check_every:
            return True
        self._links_checked = wall
        try:
            states = self.network.link_states()
        except Exception as exc:  # the network is ours: unreadable means something broke
            self.code, self.reason = EXIT_NODE_DIED, f'cannot read the hosts\' links ({exc})'
            self.say(f'experiment: error: {self.reason}')
            return False
        for host, up in sorted(states.items()):
            if self._links.get(host, True) == up:
                self._links[host] = up
                continue
            self._links[host] = up
            slaves = list(self.placement.get(host, ()))
            sim = self.data.last_status.get('sim_time', 0.0)
            h = self.network.hosts[host]
            self.events.append({'event': 'host_up' if up else 'host_down', 'host': host,
                                'namespace': h.namespace, 'address': h.address,
                                'slaves': slaves, 'sim_time': sim, 'wall_time': wall})
            which = f'slaves {format_slave_ids(slaves)}' if slaves else 'no slave'
            if up:
                self.say(f'experiment: host {host} ({h.address}) is reachable again at '
                         f't = {sim:.2f} s ({which})')
            elif self.tolerate_slave_death or not slaves:
                self.say(f'experiment: host {host} ({h.address}) went down at t = {sim:.2f} s; '
                         f'continuing without {which}')
            else:
                self.code = EXIT_NODE_DIED
                self.reason = (f'host {host} ({h.address}) went down at t = {sim:.2f} s: '
                               f'{which} unreachable')
                self.say(f'experiment: error: {self.reason} (--tolerate-slave-death goes on '
                         'without them)')
                return False
        return True

    def startup_timed_out(self, wall: float, unmatched: list[str], limit: float,
                          hint: str = '') -> None:
        """End the run: after ``limit`` wall seconds the recorder had still not discovered a
        publisher of each ``unmatched`` topic (named, with the slaves and hosts they belong
        to, and ``hint``: what to check)."""
        slaves = sorted({int(m.group(1)) for m in (re.match(r'slave_(\d+)/', t)
                                                   for t in unmatched) if m})
        where = ''
        if slaves:
            hosts = sorted(h for h, ids in self.placement.items() if set(ids) & set(slaves)) \
                if self.network is not None else []
            where = f'slave{"s" if len(slaves) > 1 else ""} {format_slave_ids(slaves)}' + \
                (f' (on host{"s" if len(hosts) > 1 else ""} {", ".join(map(str, hosts))})'
                 if hosts else '')
        others = [t for t in unmatched if not re.match(r'slave_\d+/', t)]
        seen = '; '.join(part for part in (
            f'nothing from {where}' if where else '',
            f'no publisher of {", ".join(others[:6])}' + (' ...' if len(others) > 6 else '')
            if others else '') if part)
        self.code = EXIT_NODE_DIED
        self.reason = (f'discovery incomplete after {limit:g} s: {seen}; the run did not '
                       'start')
        self.events.append({'event': 'startup_timeout', 'unmatched': unmatched,
                            'slaves': slaves, 'wall_time': wall})
        self.say(f'experiment: error: {self.reason}.' + (f' {hint}' if hint else ''))

    def date_deaths(self) -> None:
        """A dead slave's time is the last step it answered; the runner's live view of the sim
        time when it noticed (kept as ``noticed_at_sim_time``) can lag behind the world."""
        for event in self.events:
            if 'noticed_at_sim_time' in event:  # dated already
                continue
            ids = self.slaves_of.get(event['node'], ()) if event['event'] == 'node_died' else ()
            steps = [self.data.last_step[i - 1] for i in ids if i - 1 in self.data.last_step]
            if steps:
                event['noticed_at_sim_time'] = event['sim_time']
                event['sim_time'] = max(steps)

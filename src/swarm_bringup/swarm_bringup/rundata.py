"""What a run produced, gathered from messages (live, or read back from the MCAP)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from swarm_ros_common import codec, stamp_ns, vector
from swarm_ros_common.ports import slave_ports
from swarm_teleop_core import topics
from swarm_teleop_core.design import Design, jsonable
from swarm_teleop_core.following import run_follow_speed
from swarm_teleop_core.metrics import centroid_displacement, displacement_along, link_report, \
    potential_series, push_direction
from swarm_teleop_core.scenario import Scenario

from .bag import read_messages, read_metadata


@dataclass
class RunData:
    """Samples keyed by sim-time stamp [ns]."""

    scenario: Scenario
    positions: dict[int, np.ndarray] = field(default_factory=dict)
    velocities: dict[int, np.ndarray] = field(default_factory=dict)
    gains: dict[int, np.ndarray] = field(default_factory=dict)
    efforts: dict[int, np.ndarray] = field(default_factory=dict)  # |u_i| per step
    operator: dict[int, np.ndarray] = field(default_factory=dict)
    # the newest /world/links (a message, or its CDR bytes live), decoded when asked for
    newest_links: Any = None
    last_status: dict[str, float] = field(default_factory=dict)
    # what slaves said of their neighbours: a link lost (silence longer than hold_time) or back
    neighbour_reports: list[dict[str, Any]] = field(default_factory=list)
    _neighbour_lost: dict[tuple[int, int], bool] = field(default_factory=dict, repr=False)
    _held_since: dict[tuple[int, int], float] = field(default_factory=dict, repr=False)
    # per slave: [steps computed, wall time of the first and of the last] (wall ns)
    computed: dict[int, list[int]] = field(default_factory=dict)
    stepping_wall: list[int] = field(default_factory=list)  # first and last state, wall ns
    last_step: dict[int, float] = field(default_factory=dict)  # per slave: last step computed
    monitor_every: int = 1  # controller states are published every this many computed steps
    # realtime: the world's real-time factor changes (on_overload slow), as its status said
    pace_changes: list[dict[str, Any]] = field(default_factory=list)
    # realtime world: ticks it held its step for a force later than the design covers
    # (None: the world did not say: lockstep, a robot plant, or a bag of an earlier version)
    held_ticks: int | None = None
    # when the recorder got slave i's state and its force for step t: (i, t) -> wall ns
    state_arrival: dict[tuple[int, int], int] = field(default_factory=dict)
    force_arrival: dict[tuple[int, int], int] = field(default_factory=dict)
    # the swarm's namespace: absolute topic names are read relative to it (others ignored)
    namespace: str = topics.ROOT
    # the safety watchdog's e-stops and resumes, from its status (SafetyStatus)
    safety_events: list[dict[str, Any]] = field(default_factory=list)
    safety_status: Any = None  # its newest status
    # live only, undecoded: each slave's newest state, and the device's newest command
    # (topic, wall receipt time [monotonic s], CDR bytes) for a driven session's status
    newest_states: dict[int, bytes] = field(default_factory=dict, repr=False)
    newest_command: tuple[str, float, bytes] | None = None
    # the run's t = 0 and end on the stamps' clock [ns] (``run_window``): a simulator starts
    # its clock at the start signal (0, no end: every sample counts); a plant's run clock
    # counts from its epoch, before the start signal, and goes on while the nodes shut down.
    # A plant's robots move under the law before the start signal: those samples are kept
    # (negative t: every link the bodies had counts), the shut-down after ``end_ns`` is not
    start_ns: int = 0
    end_ns: int | None = None

    def __post_init__(self) -> None:
        ports = slave_ports(self.scenario)  # arms: JointState states and commands
        self._ports = ports
        self._odom = {port.state_topic: i for i, port in enumerate(ports)}
        self._state = {topics.controller_state(i + 1): i for i in range(self.scenario.n_slaves)}
        self._force = {port.command_topic: i for i, port in enumerate(ports)}

    def _row(self, table: dict[int, np.ndarray], t: int, width: tuple[int, ...]) -> np.ndarray:
        if t not in table:
            table[t] = np.full(width, np.nan)
        return table[t]

    def add(self, topic: str, msg: Any, wall_ns: int) -> None:
        """Take one deserialized message received at ``wall_ns`` (any topic, by its name
        relative to the swarm's namespace or absolute; unknown ones are ignored)."""
        s = self.scenario
        if topic.startswith('/'):
            topic = topics.relative(self.namespace, topic) or ''
        if topic in self._odom:
            i, t = self._odom[topic], stamp_ns(msg.header.stamp)
            if i == 0:
                self.stepping_wall = [self.stepping_wall[0] if self.stepping_wall else wall_ns,
                                      wall_ns]
            self.state_arrival.setdefault((i, t), wall_ns)
            if hasattr(msg, 'pose'):  # nav_msgs/Odometry
                x, v = vector(msg.pose.pose.position, s.dim), vector(msg.twist.twist.linear, s.dim)
            else:  # sensor_msgs/JointState of a joint-space slave
                x, v = np.array(msg.position[:s.dim]), np.array(msg.velocity[:s.dim])
            self._row(self.positions, t, (s.n_slaves, s.dim))[i] = x
            self._row(self.velocities, t, (s.n_slaves, s.dim))[i] = v
        elif topic in self._state:
            i, state = self._state[topic], codec.decode_controller_state(msg)
            t = int(round(state.t * 1e9))
            self._row(self.gains, t, (s.n_slaves,))[i] = state.K
            self._row(self.efforts, t, (s.n_slaves,))[i] = float(np.linalg.norm(state.force))
            self._note_neighbours(i, state)
            self.last_step[i] = state.t
            count = self.computed.setdefault(i, [0, wall_ns, wall_ns])
            count[0] += 1
            count[2] = wall_ns
        elif topic in self._force:
            self.force_arrival.setdefault((self._force[topic], stamp_ns(msg.header.stamp)),
                                          wall_ns)
        elif topic == topics.OPERATOR_FORCE:
            self.operator[stamp_ns(msg.header.stamp)] = vector(msg.wrench.force, s.dim)
        elif topic == topics.WORLD_LINKS:
            self.newest_links = msg
        elif topic == topics.SAFETY_STATUS:
            self._note_safety(msg)
        elif topic == topics.DIAGNOSTICS:  # the world's counters beyond its status fields
            for entry in msg.status:
                if entry.name == 'world_sim':
                    for pair in entry.values:
                        if pair.key == 'held_ticks':
                            self.held_ticks = int(float(pair.value))
        elif topic == topics.WORLD_STATUS:
            status = codec.decode_world_status(msg)
            factor = status.get('real_time_factor', float('nan'))
            before = self.last_status.get('real_time_factor', factor)
            if np.isfinite(factor) and factor != before:
                self.pace_changes.append({
                    'event': 'real_time_factor', 'sim_time': status['sim_time'],
                    'step': int(status['step']), 'from': before, 'to': factor,
                    'action': 'slow' if factor < before else 'recover'})
            self.last_status = status

    def _note_safety(self, msg: Any) -> None:
        """An e-stop or a resume each time the watchdog's counts go up."""
        before = self.safety_status
        trips, resumes = (0, 0) if before is None else (before.trips, before.resumes)
        if msg.trips > trips:
            self.safety_events.append({
                'event': 'estop', 'rule': msg.rule, 'reason': msg.reason,
                'slaves': list(msg.slaves), 'sim_time': float(msg.stopped_at),
                'wall_time': float(msg.stopped_at_wall)})
        if msg.resumes > resumes:
            self.safety_events.append({'event': 'resume',
                                       'sim_time': stamp_ns(msg.header.stamp) / 1e9})
        self.safety_status = msg

    def safety(self) -> dict[str, Any]:
        """metrics.json's ``safety``: whether a watchdog reported, its e-stops and resumes,
        and whether the run ended stopped."""
        last = self.safety_status
        return {'watchdog': last is not None, 'events': self.safety_events,
                'estops': sum(e['event'] == 'estop' for e in self.safety_events),
                'stopped_at_end': bool(last.stopped) if last is not None else False}

    def add_raw(self, topic: str, data: bytes) -> None:
        """Keep the newest message of a topic read only now and then (``/world/links``, for
        the progress line) undecoded: decoding every step would cost more than recording."""
        if topic == topics.WORLD_LINKS:
            self.newest_links = data
        elif topic in self._odom:
            self.newest_states[self._odom[topic]] = data
        elif topic in (topics.OPERATOR_COMMAND, topics.OPERATOR_JOY):
            import time
            self.newest_command = (topic, time.monotonic(), data)

    def swarm_velocity(self) -> np.ndarray | None:
        """The centroid's velocity from every slave's newest state (live), or None before
        every slave has one."""
        if len(self.newest_states) < self.scenario.n_slaves:
            return None
        try:
            rows = [self._ports[i].read_state(data)[3][:self.scenario.dim]
                    for i, data in self.newest_states.items()]
        except ValueError:  # wire.WireError: a malformed state, not ours to judge here
            return None
        return np.mean(rows, axis=0)

    @property
    def last_links(self) -> np.ndarray | None:
        """Rows (length, margin, in range) of the newest ``/world/links``, or None."""
        msg = self.newest_links
        if isinstance(msg, bytes):
            from rclpy.serialization import deserialize_message
            from swarm_teleop_interfaces.msg import TreeLinks
            msg = deserialize_message(msg, TreeLinks)
        return None if msg is None else codec.decode_links(msg)

    def add_force_stamp(self, topic: str, t_ns: int) -> None:
        """A slave's force for step ``t_ns`` went out (read live without decoding it)."""
        i = self._force.get(topic)
        if i is not None:
            self.last_step[i] = max(self.last_step.get(i, 0.0), t_ns / 1e9)

    def _note_neighbours(self, i: int, state: codec.ControllerState) -> None:
        """Record transitions to and from 'lost' in slave i's controller state; a loss says
        since when the neighbour was held at its last position (``held_since``)."""
        for j, (_length, status) in zip(self.scenario.tree.neighbours[i], state.links):
            if status == topics.NEIGHBOUR_HELD:
                self._held_since.setdefault((i, j), state.t)
            elif status == topics.NEIGHBOUR_FRESH:
                self._held_since.pop((i, j), None)
            lost = status == topics.NEIGHBOUR_LOST
            if lost != self._neighbour_lost.get((i, j), False):
                self._neighbour_lost[(i, j)] = lost
                report = {'reporter': topics.slave_name(i + 1),
                          'neighbour': topics.slave_name(j + 1),
                          'status': 'lost' if lost else 'back', 'sim_time': state.t}
                if lost:
                    report['held_since'] = self._held_since.pop((i, j), None)
                self.neighbour_reports.append(report)

    def answer_latencies(self, skip_steps: int = 5) -> dict[int, np.ndarray]:
        """Per slave (0-based), the pose -> force latency of each step [ms]: from the
        recorder's arrival of the state stamped t to its arrival of the force stamped t
        (both clocks the recorder's, so hosts need no common clock for it). The first
        ``skip_steps`` steps are left out: the slaves' start gate holds them."""
        result: dict[int, list[float]] = {}
        first = min((t for _i, t in self.state_arrival), default=0)
        start = first + skip_steps * int(round(self.scenario.period * 1e9))
        for (i, t), got in self.force_arrival.items():
            sent = self.state_arrival.get((i, t))
            if sent is not None and t >= start:
                result.setdefault(i, []).append((got - sent) / 1e6)
        return {i: np.array(v) for i, v in result.items()}

    def rates(self) -> dict[str, Any]:
        """Achieved rates over the run, in wall-clock terms."""
        per_slave = [(c - 1) * self.monitor_every / ((last - first) / 1e9)
                     for c, first, last in self.computed.values() if c > 1 and last > first]
        nominal = 1.0 / self.scenario.period
        result: dict[str, Any] = {'nominal_control_rate_hz': nominal}
        if per_slave:
            result.update({'control_rate_median_hz': float(np.median(per_slave)),
                           'control_rate_min_hz': float(np.min(per_slave))})
        if len(self.stepping_wall) == 2 and self.positions:
            span = (self.stepping_wall[1] - self.stepping_wall[0]) / 1e9
            sim = (max(self.positions) - min(self.positions)) / 1e9
            result['real_time_factor'] = sim / span if span > 0 else None
        return result

    def before_end(self, t_ns: Any) -> Any:
        """Whether stamps [ns] come before the run's end (``end_ns``; every one without)."""
        t = np.asarray(t_ns)
        return np.ones(t.shape, dtype=bool) if self.end_ns is None else t <= self.end_ns

    def in_window(self, t_ns: Any) -> Any:
        """Whether stamps [ns] fall within the run (``start_ns`` .. ``end_ns``)."""
        return (np.asarray(t_ns) >= self.start_ns) & self.before_end(t_ns)

    def run_neighbour_reports(self) -> list[dict[str, Any]]:
        """``neighbour_reports`` within the run, dated from its start: a plant's start-up
        (states not flowing yet) and shut-down (nodes ending) left out (``left_out``)."""
        if self.start_ns == 0 and self.end_ns is None:
            return self.neighbour_reports
        return self._dated_reports()[0]

    def left_out_reports(self) -> int:
        """How many neighbour reports ``run_neighbour_reports`` left out."""
        return self._dated_reports()[1]

    def _dated_reports(self) -> tuple[list[dict[str, Any]], int]:
        start = self.start_ns / 1e9
        out = []
        for report in self.neighbour_reports:
            if not self.in_window(int(round(report['sim_time'] * 1e9))):
                continue
            moved = {**report, 'sim_time': report['sim_time'] - start}
            if moved.get('held_since') is not None:
                moved['held_since'] = moved['held_since'] - start
            out.append(moved)
        return out, len(self.neighbour_reports) - len(out)

    def run_events(self, events: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """The supervisor's events with their run-clock times dated from the run's start
        (negative: before it, during start-up)."""
        if not self.start_ns:
            return events
        start = self.start_ns / 1e9
        return [{**e, **{k: e[k] - start for k in ('sim_time', 'noticed_at_sim_time')
                         if isinstance(e.get(k), (int, float))}} for e in events]

    def series(self) -> dict[str, np.ndarray]:
        """Aligned arrays over the steps at which every slave's state was recorded until the
        run's end (``before_end``), t counted from its start [s]."""
        times = sorted(t for t, x in self.positions.items()
                       if np.all(np.isfinite(x)) and self.before_end(t))
        t = np.array(times, dtype=np.int64) - self.start_ns
        n, d = self.scenario.n_slaves, self.scenario.dim
        x = np.array([self.positions[k] for k in times]).reshape(-1, n, d)
        v = np.array([self.velocities[k] for k in times]).reshape(-1, n, d)
        gains = np.array([self.gains.get(k, np.full(n, np.nan)) for k in times]).reshape(-1, n)
        f = np.array([self.operator.get(k, np.zeros(d)) for k in times]).reshape(-1, d)
        u = np.array([self.efforts.get(k, np.full(n, np.nan)) for k in times]).reshape(-1, n)
        return {'t': t / 1e9, 'x': x, 'v': v, 'K': gains, 'f': f, 'u_norm': u}


def metrics(data: RunData, design: Design) -> dict[str, Any]:
    """The figures of ``metrics.json`` (see README)."""
    s = data.scenario
    return {'unit': s.unit, **_metrics(data, design)}


def _metrics(data: RunData, design: Design) -> dict[str, Any]:
    s = data.scenario
    series = data.series()
    x = series['x']
    # steps at which some slave's state was not recorded are left out of every figure
    incomplete = sum(bool(data.before_end(t)) for t in data.positions) - len(x)
    if len(x) == 0:
        return {'complete': False, 'samples': 0, 'incomplete_samples': incomplete,
                'neighbour_reports': data.run_neighbour_reports(), 'safety': data.safety(),
                **data.rates()}
    report = link_report(x, s.tree, s.radius)
    vp = potential_series(x, s.tree, design.P, design.Q, design.r)
    direction = push_direction(series['f'])
    return {
        **report,
        'samples': int(len(x)),
        'incomplete_samples': incomplete,
        'final_positions': x[-1].tolist(),
        'centroid_displacement': centroid_displacement(x).tolist(),
        'centroid_displacement_along_f': displacement_along(x, direction),
        'push_direction': direction.tolist(),
        'follow_speed': jsonable(run_follow_speed(series['t'], x, series['f'])),
        'design_follow_speed': jsonable((design.validation or {}).get('follow_speed')),
        'Vp_max': float(np.max(vp)),
        'Vp_bound': float(design.Vp0 + design.Delta),
        'Vp_bound_held': bool(np.max(vp) <= design.Vp0 + design.Delta),
        'psi_max': float(design.psi_max),
        'K_max': float(np.nanmax(series['K'])) if np.any(np.isfinite(series['K'])) else None,
        'speed_final_max': float(np.linalg.norm(series['v'][-1], axis=-1).max()),
        'missed_steps': int(data.last_status.get('missed_steps', 0)),
        'latency_median_ms': data.last_status.get('latency_median_ms'),
        'latency_p99_ms': data.last_status.get('latency_p99_ms'),
        'publish_median_ms': data.last_status.get('publish_median_ms'),
        'publish_p99_ms': data.last_status.get('publish_p99_ms'),
        'relays_dropped': int(data.last_status.get('relays_dropped', 0)),
        'late_steps': int(data.last_status.get('late_steps', 0)),
        'worst_lateness_periods': int(data.last_status.get('worst_lateness', 0)),
        'held_ticks': data.held_ticks,
        'real_time_factor_changes': data.pace_changes,
        'sim_time': float(series['t'][-1]),
        'neighbour_reports': data.run_neighbour_reports(),
        **({'neighbour_reports_left_out': data.left_out_reports()} if data.start_ns else {}),
        'safety': data.safety(),
        **data.rates(),
    }


def load_bag(path: str | Path, scenario: Scenario, monitor_every: int = 1,
             namespace: str | None = None) -> RunData:
    """RunData read back from a recorded MCAP, its topics relative to the swarm's namespace
    (default: the one the bag's ``run`` metadata names, else the root)."""
    if namespace is None:
        namespace = recorded_namespace(path)
    window = read_metadata(path).get('run_window', {})
    data = RunData(scenario, monitor_every=monitor_every, namespace=namespace,
                   start_ns=int(window.get('start_ns') or 0),
                   end_ns=int(window['end_ns']) if window.get('end_ns') else None)
    for topic, _type, wall_time, msg in read_messages(path):
        data.add(topic, msg, wall_time)
    return data


def load_recorded_run(path: str | Path) -> tuple[Scenario, Design, RunData]:
    """A bag written by the runner, read alone: the scenario and design from its metadata,
    the run data from its messages. Errors name the file and what is wrong."""
    import json
    from swarm_teleop_core.errors import ScenarioError
    from swarm_teleop_core.scenario import parse_scenario
    import yaml
    from .bag import read_metadata
    if not Path(path).is_file():
        raise ScenarioError(str(path), '', 'no such bag file')
    try:
        meta = read_metadata(path)
    except Exception as exc:  # the mcap reader raises several kinds on a damaged file
        raise ScenarioError(str(path), '', f'not a readable MCAP file ({exc})') from None
    if 'scenario' not in meta or 'design' not in meta:
        raise ScenarioError(str(path), 'metadata', 'no scenario or design recorded in this bag '
                            '(was it written by the experiment runner?)')
    scenario = parse_scenario(yaml.safe_load(meta['scenario']['text']),
                              f'{path} (recorded scenario)')
    design = Design.from_dict(json.loads(meta['design']['json']))
    return scenario, design, load_bag(path, scenario)


def recorded_run_config(path: str | Path) -> dict[str, str]:
    """What ran, from the bag's ``run`` metadata (controller, clock mode, input mode, drive,
    design, delays, command); empty for bags of versions that did not record it."""
    from .bag import read_metadata
    return dict(read_metadata(path).get('run', {}))


def run_window(start_signal_ns: int, epoch_ns: int, period: float, duration: float
               ) -> dict[str, str]:
    """The bag's ``run_window`` metadata of a non-simulated plant, whose run clock counts from
    its epoch: t = 0 is the first period (the stamps' grid) at or after the start signal
    (system time ``start_signal_ns``), and the run ends ``duration`` later (none: 0)."""
    h = int(round(period * 1e9))
    since = max(int(start_signal_ns) - int(epoch_ns), 0)
    start = -(-since // h) * h
    end = start + int(round(duration * 1e9)) if duration > 0 else None
    return {'start_ns': str(start), 'end_ns': '' if end is None else str(end)}


def recorded_namespace(path: str | Path) -> str:
    """The swarm namespace a bag was recorded in (``run`` metadata; the root for bags of
    versions without namespaces)."""
    return recorded_run_config(path).get('namespace') or topics.ROOT


def run_fields(config: dict[str, str]) -> dict[str, str]:
    """The metrics.json fields of a run's configuration (``recorded_run_config``)."""
    names = {'controller': 'controller', 'clock_mode': 'mode', 'input_mode': 'input_mode',
             'drive': 'drive', 'design': 'design_method', 'namespace': 'namespace'}
    return {field: config[key] for key, field in names.items() if key in config}

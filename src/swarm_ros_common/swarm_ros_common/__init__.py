"""Helpers shared by the swarm's rclpy nodes (the mathematics stays in swarm_teleop_core)."""

from __future__ import annotations

import faulthandler
import os
from pathlib import Path
import signal
import sys
from typing import Any, Callable

from builtin_interfaces.msg import Time
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.design import Design, load_design_file
from swarm_teleop_core.errors import ScenarioError, SwarmTeleopError
from swarm_teleop_core.scenario import installed_config, load_scenario, Scenario  # noqa: F401

# Control-loop data (states, relays, forces, clock): nothing may be dropped in lockstep; the
# depth lets a slow subscriber (the recorder) lag by many steps without losing samples.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# Monitoring data (link status, controller state, markers, feedback): the same profile on
# purpose, since the runner computes its metrics from it and must not lose a sample either.
MONITOR_QOS = CONTROL_QOS

# One-shot signals that a late subscriber must still get (latched).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class NodeExit(Exception):
    """Ends the process with an exit code: raised while a node is built, or handed to
    ``request_exit`` from a callback."""

    def __init__(self, code: int, message: str = '') -> None:
        super().__init__(message)
        self.code = code


_EXIT_REQUESTS: list[NodeExit] = []  # what run_nodes' loop checks between callbacks


def request_exit(node: Node, code: int, message: str = '') -> None:
    """Ask ``run_nodes`` to end the process after this callback (an exception raised inside a
    callback would be logged as a fatal error with a traceback by the EventsExecutor)."""
    node.exit_request = NodeExit(code, message)  # type: ignore[attr-defined]
    _EXIT_REQUESTS.append(node.exit_request)


def declare(node: Node, name: str, default: Any, description: str) -> Any:
    """Declare a typed parameter (type from the default) with a description; return its value."""
    return node.declare_parameter(
        name, default, ParameterDescriptor(description=description)).value


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_ns(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def scheduling() -> str:
    """This process's scheduling policy, for its start-up log line: ``SCHED_FIFO 50`` under
    ``experiment --rt-priority 50`` (or ``chrt -f 50``), else ``SCHED_OTHER``."""
    policy = os.sched_getscheduler(0)
    names = {os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR'}
    if policy in names:
        return f'{names[policy]} {os.sched_getparam(0).sched_priority}'
    return 'SCHED_OTHER'


def to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds (rounded)."""
    return int(round(seconds * 1e9))


def vector(msg: Any, dim: int) -> np.ndarray:
    """First ``dim`` components of a geometry_msgs Vector3 or Point."""
    return np.array([msg.x, msg.y, msg.z][:dim], dtype=float)


def fill_xyz(target: Any, values: np.ndarray) -> None:
    """Write up to three components into a Vector3 or Point (missing ones are zero)."""
    padded = np.zeros(3)
    padded[:len(values)] = values
    target.x, target.y, target.z = (float(v) for v in padded)


def load_scenario_param(node: Node) -> Scenario:
    """The scenario named by the ``scenario_file`` parameter (declared here)."""
    path = declare(node, 'scenario_file', '',
                   'Scenario YAML file: the one source of truth of the swarm')
    if not path:
        raise ScenarioError('scenario_file', '', 'parameter is empty: pass '
                            '-p scenario_file:=PATH')
    return load_scenario(installed_config(path))


_DESIGNS: dict[tuple[str, bytes], Design] = {}


def load_design_param(node: Node, scenario: Scenario) -> Design:
    """The design from ``design_file`` (``design --json`` output), else from the scenario."""
    path = declare(node, 'design_file', '',
                   'Design JSON written by `design --json`; empty: design from the scenario')
    if path:
        design = load_design_file(path)
        if len(design.B) != scenario.n_slaves:
            raise ScenarioError(path, 'B', f'design is for {len(design.B)} slaves, the '
                                f'scenario has {scenario.n_slaves}')
    else:  # slaves composed in one process share the (slow) automatic design
        key = (str(scenario.source), Path(scenario.source).read_bytes()
               if Path(str(scenario.source)).is_file() else b'')
        if key not in _DESIGNS:
            _DESIGNS[key] = make_design(scenario)
        design = _DESIGNS[key]
    if not design.runnable:
        raise SwarmTeleopError(f'{Path(path).name if path else scenario.source}: '
                               f'infeasible design: {design.failure}')
    return design


EXECUTORS = ('events', 'single')
EXECUTOR_ENV = 'SWARM_EXECUTOR'


def make_executor(kind: str, context: Any = None) -> Any:
    """``events``: rclpy's EventsExecutor (callbacks dispatched from C++, several times less
    overhead per message); ``single``: the SingleThreadedExecutor."""
    if kind not in EXECUTORS:
        raise SwarmTeleopError(f'executor: must be one of {", ".join(EXECUTORS)}, got {kind!r}')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def executor_kind(argv: list[str]) -> tuple[str, list[str]]:
    """``--executor KIND`` taken out of the command line (default ``$SWARM_EXECUTOR`` or
    ``events``); returns it and the rest."""
    kind = os.environ.get(EXECUTOR_ENV, 'events')
    rest = []
    words = iter(argv)
    for word in words:
        if word == '--executor':
            kind = next(words, '')
        elif word.startswith('--executor='):
            kind = word.split('=', 1)[1]
        else:
            rest.append(word)
    return kind, rest


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Jazzy-style process entry for one node (see ``run_nodes``)."""
    return run_nodes(lambda: [factory()], args)


def run_nodes(factory: Callable[[], list[Node]], args: list[str] | None = None) -> int:
    """Jazzy-style process entry: create the nodes, spin them in one executor until Ctrl-C or
    shutdown; user errors exit 2. ``--executor events|single`` picks the executor."""
    prog = Path(sys.argv[0]).name
    kind, args = executor_kind(list(sys.argv if args is None else args))
    nodes: list[Node] = []
    code = 0
    if kind not in EXECUTORS:
        print(f'{prog}: error: --executor: must be one of {", ".join(EXECUTORS)}, got '
              f'{kind!r}', file=sys.stderr)
        return 2
    # Ctrl-C / SIGTERM end the spin loop between callbacks: rclpy's own handler would shut
    # the context down under a running callback, whose next publish then raises.
    stop = _StopSignal()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    _EXIT_REQUESTS.clear()
    # the loop runs once per callback: a flag set on shutdown is cheaper than rclpy.ok()
    shut_down: list[bool] = []
    rclpy.get_default_context().on_shutdown(lambda: shut_down.append(True))
    try:
        executor = make_executor(kind)
        nodes = factory()
        for node in nodes:
            executor.add_node(node)
        while not shut_down and stop.received is None:
            executor.spin_once(timeout_sec=0.1)
            if _EXIT_REQUESTS:
                raise _EXIT_REQUESTS[0]
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeExit as done:
        code = done.code
        if str(done):
            print(f'{prog}: {done}', file=sys.stderr if code else sys.stdout)
    except SwarmTeleopError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        # the teardown is bounded: a Fast DDS call can block for good while holding Python's
        # lock (seen: a shared-memory port's mutex left locked by a killed process), where no
        # signal handler runs any more; a C watchdog then ends the process (exit 1, the
        # stacks on stderr), so that stopping a node never leaves it running
        stop.tearing_down = True
        faulthandler.dump_traceback_later(TEARDOWN_LIMIT, exit=True)
        try:
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return code


TEARDOWN_LIMIT = 10.0  # wall seconds a node's teardown may take before the process ends anyway


class _StopSignal:
    """SIGINT / SIGTERM handler: the first asks the spin loop to end, a second one interrupts
    whatever is running (a stuck callback); during the teardown further ones are ignored (a
    script's ``trap 'kill 0' EXIT`` after Ctrl-C would otherwise interrupt it half-way)."""

    def __init__(self) -> None:
        self.received: int | None = None
        self.tearing_down = False

    def __call__(self, signum: int, _frame: Any) -> None:
        if self.tearing_down:
            return
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signum

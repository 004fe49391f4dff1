"""A node process's entry: build the nodes, spin them until Ctrl-C, SIGTERM or an exit request,
then tear them down within a bounded time; user errors exit 2 with one line."""

from __future__ import annotations

import faulthandler
import os
from pathlib import Path
import signal
import sys
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from swarm_teleop_core.errors import SwarmTeleopError

from .executors import EXECUTORS, executor_kind, make_executor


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


def scheduling() -> str:
    """This process's scheduling policy, for its start-up log line: ``SCHED_FIFO 50`` under
    ``experiment --rt-priority 50`` (or ``chrt -f 50``), else ``SCHED_OTHER``."""
    policy = os.sched_getscheduler(0)
    names = {os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR'}
    if policy in names:
        return f'{names[policy]} {os.sched_getparam(0).sched_priority}'
    return 'SCHED_OTHER'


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

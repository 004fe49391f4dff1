"""The executors a node process can spin in, and the ``--executor`` option that picks one."""

from __future__ import annotations

import os
from typing import Any

from swarm_teleop_core.errors import SwarmTeleopError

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

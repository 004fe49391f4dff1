"""Shared helpers of the command-line tools: one-line errors and exit code 2, no traceback."""

from __future__ import annotations

import functools
from pathlib import Path
import sys
from typing import Any, Callable

from ..errors import SwarmTeleopError

EXIT_USAGE = 2


def friendly_errors(main: Callable[..., int]) -> Callable[..., int]:
    """Turn project errors into 'prog: error: ...' on stderr and exit code 2."""
    @functools.wraps(main)
    def wrapper(*args: Any, **kwargs: Any) -> int:
        prog = Path(sys.argv[0]).name or 'swarm'
        try:
            return main(*args, **kwargs)
        except SwarmTeleopError as exc:
            print(f'{prog}: error: {exc}', file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt:
            print(f'{prog}: interrupted', file=sys.stderr)
            return 130
    return wrapper

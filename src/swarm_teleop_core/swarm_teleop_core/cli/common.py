"""Shared helpers of the command-line tools: one-line errors and exit code 2, no traceback."""

from __future__ import annotations

import functools
import json
from pathlib import Path
import sys
from typing import Any, Callable

from ..design import Design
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


def load_design_file(path: str) -> Design:
    """A design written by ``design --json`` (or the experiment runner)."""
    from ..errors import ScenarioError
    try:
        data = json.loads(Path(path).read_text(encoding='utf-8'))
    except OSError as exc:
        raise ScenarioError(path, '', f'cannot read design file ({exc.strerror})') from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(path, '', f'invalid JSON at line {exc.lineno}: {exc.msg}') from None
    try:
        return Design.from_dict(data)
    except (TypeError, ValueError, KeyError) as exc:
        raise ScenarioError(path, '', f'not a design file ({exc})') from None
